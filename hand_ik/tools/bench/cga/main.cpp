// hand_ik_bench_cga: each typed CGA construction against hand-written Euclidean
// vector code on the same inputs, in one run, and the ratio cga / euclid.
//
//   rosrun hand_ik hand_ik_bench_cga [--benchmark_repetitions=5] [--benchmark_filter=...]
//
// Every benchmark walks the same kInputs precomputed random cases per iteration
// and reports CPU time per construction; the table at the end divides each CGA
// time by its Euclidean baseline (median over repetitions when there are any).

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "hand_ik/cga/cga.hpp"

namespace {

using hand_ik::cga::Vec3;
namespace cga = hand_ik::cga;

constexpr int kInputs = 1024;

struct Case {
  Vec3 a, b, c, d;  // points
  double r1, r2;    // radii
  Vec3 u, v;        // unit directions
  double d1, d2;    // plane distances
  double angle;
};

const std::vector<Case>& cases() {
  static const std::vector<Case> all = [] {
    std::mt19937_64 rng(2024);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    std::uniform_real_distribution<double> radius(0.6, 1.5);
    const auto vec = [&] { return Vec3(unit(rng), unit(rng), unit(rng)); };
    std::vector<Case> out;
    for (int k = 0; k < kInputs; ++k) {
      Case c;
      c.a = vec();
      c.b = vec();
      c.c = vec();
      c.d = vec();
      c.r1 = radius(rng);
      c.r2 = radius(rng);
      c.u = vec().normalized();
      c.v = vec().normalized();
      c.d1 = unit(rng);
      c.d2 = unit(rng);
      c.angle = 3.0 * unit(rng);
      out.push_back(c);
    }
    return out;
  }();
  return all;
}

// Times f over every case per iteration (its result kept from the optimiser) and reports
// items = constructions. eachIndex: the same over k = 0..count-1, for inputs prepared
// outside the timed loop.
template <class F>
void each(benchmark::State& state, F&& f) {
  for (auto _ : state)
    for (const Case& c : cases()) benchmark::DoNotOptimize(f(c));
  state.SetItemsProcessed(state.iterations() * kInputs);
}
template <class F>
void eachIndex(benchmark::State& state, std::size_t count, F&& f) {
  for (auto _ : state)
    for (std::size_t k = 0; k < count; ++k) benchmark::DoNotOptimize(f(k));
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(count));
}

// --- sphere ∨ sphere -> circle (centre, radius, normal) --------------------------------
void cgaSphereSphereMeet(benchmark::State& state) {
  each(state,
       [](const Case& c) { return cga::meet(cga::sphere(c.a, c.r1), cga::sphere(c.b, c.r2)); });
}
void cgaSphereSphereCircle(benchmark::State& state) {
  each(state, [](const Case& c) {
    return cga::circleParams(cga::meet(cga::sphere(c.a, c.r1), cga::sphere(c.b, c.r2)));
  });
}
void euclidSphereSphereCircle(benchmark::State& state) {
  each(state, [](const Case& c) {
    const Vec3 delta = c.b - c.a;
    const double dist2 = delta.squaredNorm();
    cga::CircleParams out;
    if (dist2 > 0.0) {
      const double dist = std::sqrt(dist2);
      const Vec3 u = delta / dist;
      const double along = (dist2 + c.r1 * c.r1 - c.r2 * c.r2) / (2.0 * dist);
      const double h2 = c.r1 * c.r1 - along * along;
      out.kind = h2 >= 0.0 ? cga::SplitKind::kReal : cga::SplitKind::kImaginary;
      out.centre = c.a + along * u;
      out.normal = -u;
      out.radius = std::sqrt(std::abs(h2));
    }
    return out;
  });
}

// --- line ∨ sphere -> two points (the FABRIK step) -------------------------------------
void cgaLineSphere(benchmark::State& state) {
  each(state, [](const Case& c) {
    return cga::split(cga::meet(cga::lineThrough(c.a, c.b), cga::sphere(c.c, c.r1)));
  });
}
void euclidLineSphere(benchmark::State& state) {
  each(state, [](const Case& c) {
    const Vec3 d = c.b - c.a, f = c.a - c.c;
    const double qa = d.squaredNorm(), qb = 2.0 * d.dot(f);
    const double qc = f.squaredNorm() - c.r1 * c.r1;
    cga::Split out;
    if (qa > 0.0) {
      const double disc = qb * qb - 4.0 * qa * qc;
      const Vec3 foot = c.a + (-qb / (2.0 * qa)) * d;
      if (disc > 0.0) {
        const Vec3 off = (std::sqrt(disc) / (2.0 * qa)) * d;
        out = cga::Split{cga::SplitKind::kReal, foot + off, foot - off};
      } else {
        out = cga::Split{cga::SplitKind::kImaginary, foot, foot};
      }
    }
    return out;
  });
}

// --- circle ∨ plane -> two points (circle = sphere(a, r1) ∩ plane(u, u·a)) ----------------
void cgaCirclePlane(benchmark::State& state) {
  each(state, [](const Case& c) {
    const cga::Circle circle = cga::meet(cga::sphere(c.a, c.r1), cga::plane(c.u, c.u.dot(c.a)));
    return cga::split(cga::meet(circle, cga::plane(c.v, c.d1)));
  });
}
void euclidCirclePlane(benchmark::State& state) {
  each(state, [](const Case& c) {
    const Vec3 dir = c.u.cross(c.v);
    const double len2 = dir.squaredNorm();
    cga::Split out;
    if (len2 > 0.0) {
      const Vec3 p0 = (c.u.dot(c.a) * c.v.cross(dir) + c.d1 * dir.cross(c.u)) / len2;
      const Vec3 foot = p0 + ((c.a - p0).dot(dir) / len2) * dir;
      const double h2 = c.r1 * c.r1 - (foot - c.a).squaredNorm();
      if (h2 > 0.0) {
        const Vec3 off = std::sqrt(h2 / len2) * dir;
        out = cga::Split{cga::SplitKind::kReal, foot - off, foot + off};
      } else {
        out = cga::Split{cga::SplitKind::kImaginary, foot, foot};
      }
    }
    return out;
  });
}

// --- plane ∨ plane -> line (unit direction, closest point to the origin) -----------------
struct LineOut {
  Vec3 direction, point;
};
void cgaPlanePlane(benchmark::State& state) {
  each(state, [](const Case& c) {
    const cga::Line l = cga::meet(cga::plane(c.u, c.d1), cga::plane(c.v, c.d2));
    return LineOut{cga::direction(l), cga::closestPointToOrigin(l)};
  });
}
void euclidPlanePlane(benchmark::State& state) {
  each(state, [](const Case& c) {
    const Vec3 dir = c.u.cross(c.v);
    const double len2 = dir.squaredNorm();
    LineOut out{Vec3::Zero(), Vec3::Zero()};
    if (len2 > 0.0) {
      out.direction = dir / std::sqrt(len2);
      out.point = (c.d1 * c.v.cross(dir) + c.d2 * dir.cross(c.u)) / len2;
    }
    return out;
  });
}

// --- plane through three points / through two points and a direction ---------------------
struct PlaneOut {
  Vec3 normal;
  double distance;
};
void cgaPlaneThrough(benchmark::State& state) {
  each(state, [](const Case& c) {
    const cga::Plane p = cga::planeThrough(c.a, c.b, c.c);
    return PlaneOut{cga::normal(p), cga::distance(p)};
  });
}
// The Euclidean plane with (unnormalised) normal n through point a; zero for n = 0.
PlaneOut planeFromNormal(const Vec3& n, const Vec3& a) {
  const double len = n.norm();
  PlaneOut out{Vec3::Zero(), 0.0};
  if (len > 0.0) {
    out.normal = n / len;
    out.distance = out.normal.dot(a);
  }
  return out;
}
void euclidPlaneThrough(benchmark::State& state) {
  each(state, [](const Case& c) { return planeFromNormal((c.b - c.a).cross(c.c - c.a), c.a); });
}
void cgaPlaneThroughWithDirection(benchmark::State& state) {
  each(state, [](const Case& c) {
    const cga::Plane p = cga::planeThroughWithDirection(c.a, c.b, c.u);
    return PlaneOut{cga::normal(p), cga::distance(p)};
  });
}
void euclidPlaneThroughWithDirection(benchmark::State& state) {
  each(state, [](const Case& c) { return planeFromNormal((c.b - c.a).cross(c.u), c.a); });
}

// --- sphere through four points ----------------------------------------------------------
void cgaSphereThrough(benchmark::State& state) {
  each(state,
       [](const Case& c) { return cga::sphereParams(cga::sphereThrough(c.a, c.b, c.c, c.d)); });
}
void euclidSphereThrough(benchmark::State& state) {
  each(state, [](const Case& c) {
    // 2 (p_i − a)·x = |p_i|² − |a|², solved by Cramer's rule.
    const Vec3 e1 = c.b - c.a, e2 = c.c - c.a, e3 = c.d - c.a;
    const double a2 = c.a.squaredNorm();
    const Vec3 rhs(0.5 * (c.b.squaredNorm() - a2), 0.5 * (c.c.squaredNorm() - a2),
                   0.5 * (c.d.squaredNorm() - a2));
    const double det = e1.dot(e2.cross(e3));
    cga::SphereParams out;
    if (det != 0.0) {
      const Vec3 centre =
          (rhs.x() * e2.cross(e3) + rhs.y() * e3.cross(e1) + rhs.z() * e1.cross(e2)) / det;
      out = cga::SphereParams{cga::SplitKind::kReal, centre, (centre - c.a).norm()};
    }
    return out;
  });
}

// --- rotors and motors vs Eigen quaternions ----------------------------------------------
void cgaRotorBetween(benchmark::State& state) {
  each(state, [](const Case& c) { return cga::rotorBetween(c.u, c.v); });
}
void euclidRotorBetween(benchmark::State& state) {
  each(state, [](const Case& c) { return Eigen::Quaterniond::FromTwoVectors(c.u, c.v); });
}
void cgaRotorApply(benchmark::State& state) {
  std::vector<cga::Rotor> rotors;
  for (const Case& c : cases()) rotors.push_back(cga::rotor(c.u, c.angle));
  eachIndex(state, kInputs, [&](std::size_t k) { return cga::apply(rotors[k], cases()[k].a); });
}
void euclidRotorApply(benchmark::State& state) {
  std::vector<Eigen::Quaterniond> rotors;
  for (const Case& c : cases()) rotors.emplace_back(Eigen::AngleAxisd(c.angle, c.u));
  eachIndex(state, kInputs, [&](std::size_t k) { return Vec3(rotors[k] * cases()[k].a); });
}
void cgaMotorApply(benchmark::State& state) {
  std::vector<cga::Motor> motors;
  for (const Case& c : cases())
    motors.push_back(cga::motor(cga::translator(c.b), cga::rotor(c.u, c.angle)));
  eachIndex(state, kInputs, [&](std::size_t k) { return cga::apply(motors[k], cases()[k].a); });
}
struct RigidTransform {
  Eigen::Quaterniond q;
  Vec3 t;
};
void euclidMotorApply(benchmark::State& state) {
  std::vector<RigidTransform> motors;
  for (const Case& c : cases())
    motors.push_back(RigidTransform{Eigen::Quaterniond(Eigen::AngleAxisd(c.angle, c.u)), c.b});
  eachIndex(state, kInputs, [&](std::size_t k) {
    const RigidTransform& m = motors[k];
    return Vec3(m.q * cases()[k].a + m.t);
  });
}
void cgaMotorCompose(benchmark::State& state) {
  std::vector<cga::Motor> motors;
  for (const Case& c : cases())
    motors.push_back(cga::motor(cga::translator(c.b), cga::rotor(c.u, c.angle)));
  eachIndex(state, kInputs - 1,
            [&](std::size_t k) { return cga::geometricProduct(motors[k], motors[k + 1]); });
}
void euclidMotorCompose(benchmark::State& state) {
  std::vector<RigidTransform> motors;
  for (const Case& c : cases())
    motors.push_back(RigidTransform{Eigen::Quaterniond(Eigen::AngleAxisd(c.angle, c.u)), c.b});
  eachIndex(state, kInputs - 1, [&](std::size_t k) {
    const RigidTransform& a = motors[k];
    const RigidTransform& b = motors[k + 1];
    return RigidTransform{a.q * b.q, a.q * b.t + a.t};
  });
}

/// Prints the usual console output, then the cga / euclid table.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      const bool aggregate = run.run_type == Run::RT_Aggregate;
      if (aggregate && run.aggregate_name != "median") continue;
      const std::string name = run.run_name.function_name;
      const double ns = run.GetAdjustedCPUTime() / kInputs;  // time unit: ns
      if (aggregate) {
        median_[name] = ns;
      } else {
        samples_[name].push_back(ns);
      }
    }
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    std::printf("\n%-36s %12s %12s %8s  %s\n", "construction", "cga ns", "euclid ns", "ratio",
                "goal <= 3x");
    for (const auto& [name, unused] : samples_) {
      (void)unused;
      if (name.rfind("cga/", 0) != 0) continue;
      const std::string base = name.substr(4);
      const std::string euclid = "euclid/" + baseline(base);
      if (samples_.count(euclid) == 0) continue;
      const double t_cga = value(name), t_euclid = value(euclid);
      const double ratio = t_cga / t_euclid;
      std::printf("%-36s %12.2f %12.2f %8.2f  %s\n", base.c_str(), t_cga, t_euclid, ratio,
                  ratio <= 3.0 ? "met" : "MISSED");
    }
  }

 private:
  static std::string baseline(const std::string& base) {
    // The meet-only variant is compared with the full Euclidean circle.
    return base == "sphere_sphere_meet_only" ? "sphere_sphere_circle" : base;
  }
  double value(const std::string& name) const {
    const auto m = median_.find(name);
    if (m != median_.end()) return m->second;
    const std::vector<double>& s = samples_.at(name);
    return *std::min_element(s.begin(), s.end());
  }
  std::map<std::string, std::vector<double>> samples_;
  std::map<std::string, double> median_;
};

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
      std::printf(
          "hand_ik_bench_cga: times each hand_ik::cga construction against hand-written\n"
          "Euclidean code on the same %d random inputs and prints cga/euclid ratios.\n"
          "Google Benchmark flags apply, e.g. --benchmark_repetitions=5.\n\n",
          kInputs);
      benchmark::PrintDefaultHelp();
      return 0;
    }
  }
  const struct {
    const char* name;
    void (*fn)(benchmark::State&);
  } table[] = {
      {"cga/sphere_sphere_meet_only", cgaSphereSphereMeet},
      {"cga/sphere_sphere_circle", cgaSphereSphereCircle},
      {"euclid/sphere_sphere_circle", euclidSphereSphereCircle},
      {"cga/line_sphere_split", cgaLineSphere},
      {"euclid/line_sphere_split", euclidLineSphere},
      {"cga/circle_plane_split", cgaCirclePlane},
      {"euclid/circle_plane_split", euclidCirclePlane},
      {"cga/plane_plane_line", cgaPlanePlane},
      {"euclid/plane_plane_line", euclidPlanePlane},
      {"cga/plane_through_3_points", cgaPlaneThrough},
      {"euclid/plane_through_3_points", euclidPlaneThrough},
      {"cga/plane_through_2_points_dir", cgaPlaneThroughWithDirection},
      {"euclid/plane_through_2_points_dir", euclidPlaneThroughWithDirection},
      {"cga/sphere_through_4_points", cgaSphereThrough},
      {"euclid/sphere_through_4_points", euclidSphereThrough},
      {"cga/rotor_between", cgaRotorBetween},
      {"euclid/rotor_between", euclidRotorBetween},
      {"cga/rotor_apply", cgaRotorApply},
      {"euclid/rotor_apply", euclidRotorApply},
      {"cga/motor_apply", cgaMotorApply},
      {"euclid/motor_apply", euclidMotorApply},
      {"cga/motor_compose", cgaMotorCompose},
      {"euclid/motor_compose", euclidMotorCompose},
  };
  for (const auto& entry : table) {
    benchmark::RegisterBenchmark(entry.name, entry.fn)->Unit(benchmark::kNanosecond);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}
