// hand_ik_bench_hand: full-hand update (hand_ik::hand::Tracker) from eight markers (seed
// layout: five fingertips, hand root, two palm markers) vs the same per-frame problem solved
// by orocos KDL's ChainIkSolverPos_LMA on the five finger chains of the same URDF
// (hand_root -> marker_<f>_tip, position-only task weights (1,1,1,0,0,0)), warm-started from
// the previous frame's solution. Both run on the same frames in the same process, frame by
// frame in turn (a rotating order), so that the machine's clock changes reach all alike; the ratio
// of the medians is the figure to quote (docs/benchmarks.md).
//
// Frames: forward kinematics of the URDF along a smooth 100 Hz motion (palm moving and
// turning, every finger flexing, DIP = 2/3 PIP), markers from the marker links. KDL is given
// the true hand_root pose (the palm step is free for it); the tracker fits the palm itself.
//
// Usage: rosrun hand_ik hand_ik_bench_hand [--frames N] [--urdf PATH] [--markers PATH]
//        [--lma-eps E]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl_parser/kdl_parser.hpp>

#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hh = hand_ik::hand;
using Clock = std::chrono::steady_clock;

namespace {

struct Stats {
  double median{0.0};
  double p99{0.0};
  double max{0.0};
};

Stats stats(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.median = v[v.size() / 2];
  s.p99 = v[static_cast<std::size_t>(0.99 * static_cast<double>(v.size() - 1))];
  s.max = v.back();
  return s;
}

Eigen::Isometry3d rootPose(double t) {
  Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
  r.translation() = Eigen::Vector3d(0.3 + 0.05 * std::sin(t), 0.1 * std::cos(0.7 * t), 1.0);
  r.linear() = (Eigen::AngleAxisd(0.4 * std::sin(0.5 * t) + 0.3, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(0.3 * std::cos(0.3 * t), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return r;
}

/// Smooth coupled motion inside the URDF limits, PIP above the two-solution range.
void anglesAt(const hh::HandModel& model, double t, double* q) {
  for (int j = 0; j < model.jointCount(); ++j) q[j] = 0.0;
  for (int f = 0; f < hh::kFingers; ++f) {
    const hh::FingerModel& fm = model.finger(hh::fingerAt(f));
    const double phase = 0.8 * f;
    const double ratio = f == 0 ? 0.5 : 2.0 / 3.0;
    const double flex_lo = std::max(fm.lower[1], -0.2) + 0.05;
    const double flex_hi = std::min(fm.upper[1], 1.2) - 0.05;
    const double mid_lo = 0.45;
    const double mid_hi = std::min(fm.upper[2], fm.upper[3] / ratio) - 0.05;
    q[fm.joint[0]] = (f == 0 ? 0.2 : 0.06 * (2.5 - f)) + 0.05 * std::sin(2.0 * t + phase);
    q[fm.joint[1]] = flex_lo + (flex_hi - flex_lo) * (0.5 + 0.45 * std::sin(3.0 * t + phase));
    q[fm.joint[2]] = mid_lo + (mid_hi - mid_lo) * (0.5 + 0.45 * std::sin(2.5 * t + phase));
    q[fm.joint[3]] = ratio * q[fm.joint[2]];
  }
}

[[noreturn]] void usage(int code) {
  std::printf(
      "Usage: hand_ik_bench_hand [--frames N] [--urdf PATH] [--markers PATH] [--lma-eps E]\n"
      "  Full-hand tracker update vs KDL ChainIkSolverPos_LMA on the five finger chains\n"
      "  (warm-started), same frames, same run. Prints median / p99 per frame and the ratio.\n"
      "  Defaults: --frames 3000 --urdf config/urdf/hand_right.urdf --markers\n"
      "  config/markers_seed.yaml (config/markers_glove.yaml: the glove layout, its *_middle\n"
      "  markers fitted by the tracker) --lma-eps 1e-7 (KDL then reaches the tracker's tip "
      "accuracy).\n");
  std::exit(code);
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 3000;
  std::string urdf_path = "config/urdf/hand_right.urdf";
  std::string map_path = "config/markers_seed.yaml";
  double lma_eps = 1e-7;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") usage(0);
    if (i + 1 >= argc) usage(2);
    if (a == "--frames") {
      frames = std::atoi(argv[++i]);
    } else if (a == "--urdf") {
      urdf_path = argv[++i];
    } else if (a == "--markers") {
      map_path = argv[++i];
    } else if (a == "--lma-eps") {
      lma_eps = std::atof(argv[++i]);
    } else {
      usage(2);
    }
  }
  std::ifstream in(urdf_path);
  if (!in) {
    std::fprintf(stderr, "hand_ik_bench_hand: cannot read %s (run from the package root)\n",
                 urdf_path.c_str());
    return 1;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string urdf = ss.str();
  const hh::HandModel model = hh::HandModel::fromUrdfString(urdf, hh::loadMarkerMap(map_path));

  // Frames from FK.
  auto data = std::make_unique<hh::HandData>(model);
  std::vector<hh::MarkerFrame> input(static_cast<std::size_t>(frames));
  std::vector<Eigen::Isometry3d> roots(static_cast<std::size_t>(frames));
  std::vector<double> q(hh::kMaxJoints, 0.0);
  for (int i = 0; i < frames; ++i) {
    const double t = 0.01 * i;
    anglesAt(model, t, q.data());
    roots[i] = rootPose(3.0 * t);
    (void)hh::forwardKinematics(model, q.data(), roots[i], *data);
    input[i].stamp = t;
    for (int m = 0; m < model.markerCount(); ++m) {
      input[i].position[m] = data->marker_position[m];
      input[i].visible[m] = true;
    }
  }

  // The tracker variants on the same frames: the seed's order (FABRIK every frame, then the
  // coupled solve), the default (the coupled solve first, FABRIK only as its fallback) and
  // the default with one of its parts changed.
  struct Variant {
    const char* row;    // "Tracker::update, <row>"
    const char* ratio;  // "ratio KDL / tracker (<ratio>)"
    hh::TrackerParams params;
    std::vector<double> times;
    std::vector<double> residuals;
  };
  std::vector<Variant> variants;
  auto add = [&](const char* row, const char* ratio, auto change) {
    Variant v{row, ratio, hh::TrackerParams{}, {}, {}};
    change(v.params);
    variants.push_back(std::move(v));
  };
  add("FABRIK every frame", "FABRIK every frame",
      [](hh::TrackerParams& p) { p.solver.run_fabrik_when_coupled = true; });
  add("default", "default", [](hh::TrackerParams&) {});
  // Each frame's palm fit as it is.
  add("palm filter off", "palm filter off",
      [](hh::TrackerParams& p) { p.continuity.palm_acceleration = 0.0; });
  // Each frame's coupled solution as it is.
  add("flexion filter off", "flexion filter off",
      [](hh::TrackerParams& p) { p.continuity.flexion_noise = 0.0; });
  // Told that these frames are exact (~solver/marker_noise 1 um, the filters' measurement
  // noise): what a user declares for synthetic data.
  add("declared exact", "declared exact, marker_noise 1 um",
      [](hh::TrackerParams& p) { p.solver.marker_noise = 1e-6; });

  // KDL LMA on the five finger chains of the same URDF.
  KDL::Tree tree;
  if (!kdl_parser::treeFromString(urdf, tree)) {
    std::fprintf(stderr, "hand_ik_bench_hand: kdl_parser failed on %s\n", urdf_path.c_str());
    return 1;
  }
  struct FingerKdl {
    KDL::Chain chain;
    std::unique_ptr<KDL::ChainIkSolverPos_LMA> ik;
    std::unique_ptr<KDL::ChainFkSolverPos_recursive> fk;
    KDL::JntArray q;
    int marker{-1};
  };
  std::vector<FingerKdl> fingers(hh::kFingers);
  Eigen::Matrix<double, 6, 1> weights;
  weights << 1, 1, 1, 0, 0, 0;
  for (int f = 0; f < hh::kFingers; ++f) {
    FingerKdl& k = fingers[f];
    k.marker = model.finger(hh::fingerAt(f)).tip_marker;
    const std::string tip = model.marker(k.marker).link;
    if (!tree.getChain("hand_root", tip, k.chain)) {
      std::fprintf(stderr, "hand_ik_bench_hand: no KDL chain hand_root -> %s\n", tip.c_str());
      return 1;
    }
    k.ik = std::make_unique<KDL::ChainIkSolverPos_LMA>(k.chain, weights, lma_eps, 500, 1e-15);
    k.fk = std::make_unique<KDL::ChainFkSolverPos_recursive>(k.chain);
    k.q = KDL::JntArray(k.chain.getNrOfJoints());
    for (unsigned j = 0; j < k.q.rows(); ++j) k.q(j) = 0.3;  // same start as the tracker
  }
  // Interleaved: each frame goes to every tracker variant and to KDL, in an order that
  // rotates from frame to frame, so that a change of the machine's clock during the run
  // (seen here: KDL 100-130 us on the same frames from run to run) reaches every solver
  // alike and the ratios of their medians stay the figures to quote.
  std::vector<std::unique_ptr<hh::Tracker>> trackers;
  for (Variant& v : variants) {
    trackers.push_back(std::make_unique<hh::Tracker>(model, v.params));
    v.times.reserve(input.size());
    v.residuals.reserve(input.size() * hh::kFingers);
  }
  std::vector<double> t_kdl;
  std::vector<double> r_kdl;
  t_kdl.reserve(input.size());
  r_kdl.reserve(input.size() * hh::kFingers);
  KDL::JntArray out;
  auto solveKdl = [&](int i) {
    const Eigen::Isometry3d to_root = roots[i].inverse();
    double total = 0.0;
    for (FingerKdl& k : fingers) {
      const Eigen::Vector3d p = to_root * input[i].position[k.marker];
      const KDL::Frame target(KDL::Vector(p.x(), p.y(), p.z()));
      out.resize(k.q.rows());
      const auto t0 = Clock::now();
      (void)k.ik->CartToJnt(k.q, target, out);
      const auto t1 = Clock::now();
      total += std::chrono::duration<double>(t1 - t0).count();
      k.q = out;  // warm start for the next frame
      KDL::Frame reached;
      (void)k.fk->JntToCart(out, reached);
      r_kdl.push_back((reached.p - target.p).Norm());
    }
    t_kdl.push_back(total);
  };
  auto solveTracker = [&](std::size_t v, int i) {
    const auto t0 = Clock::now();
    const hh::HandPose& pose = trackers[v]->update(input[i]);
    const auto t1 = Clock::now();
    variants[v].times.push_back(std::chrono::duration<double>(t1 - t0).count());
    for (const hh::FingerResult& r : pose.fingers) variants[v].residuals.push_back(r.residual);
  };
  const std::size_t solvers = variants.size() + 1;  // the variants, then KDL
  for (int i = 0; i < frames; ++i) {
    for (std::size_t k = 0; k < solvers; ++k) {
      const std::size_t which = (k + static_cast<std::size_t>(i)) % solvers;
      if (which == variants.size())
        solveKdl(i);
      else
        solveTracker(which, i);
    }
  }

  const Stats sk = stats(t_kdl);
  const Stats rk = stats(r_kdl);
  std::printf("hand_ik_bench_hand: %d frames, %s, %d markers (%s)\n", frames, urdf_path.c_str(),
              model.markerCount(), map_path.c_str());
  std::printf("%-34s %10s %10s %10s | %12s %12s\n", "per frame (5 fingers)", "median us", "p99 us",
              "max us", "tip res med", "tip res max");
  auto row = [](const std::string& name, const Stats& t, const Stats& r) {
    std::printf("%-34s %10.2f %10.2f %10.2f | %9.4f mm %9.4f mm\n", name.c_str(), t.median * 1e6,
                t.p99 * 1e6, t.max * 1e6, r.median * 1e3, r.max * 1e3);
  };
  for (const Variant& v : variants)
    row(std::string("Tracker::update, ") + v.row, stats(v.times), stats(v.residuals));
  row("KDL ChainIkSolverPos_LMA x5", sk, rk);
  for (std::size_t i = 0; i < variants.size(); ++i) {
    const Stats t = stats(variants[i].times);
    std::printf("ratio KDL / tracker (%s): median %.1fx, p99 %.1fx", variants[i].ratio,
                sk.median / t.median, sk.p99 / t.p99);
    if (i == 0) std::printf(" (KDL eps %.1e, given the true palm pose)", lma_eps);
    std::printf("\n");
  }
  return 0;
}
