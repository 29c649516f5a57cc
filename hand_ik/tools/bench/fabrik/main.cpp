// hand_ik_bench_fabrik: FABRIK against CCD, Jacobian DLS (same library, same chain
// description) and orocos KDL's ChainIkSolverPos_LMA and ChainIkSolverPos_NR_JL (on the
// equivalent revolute chain), on identical seeded targets, in one run:
//   (a) finger: 3 bones, planar hinges with flexion limits, reachable targets;
//   (b) the FABRIK paper's test: an unconstrained 10-bone 3D chain, reachable targets;
//   (c) tracking: a smooth 1000-frame fingertip path, every solver warm-started from its
//       own previous solution.
// Prints per solver: success rate, mean / median / p99 iterations, median / p99 time per solve,
// and the median time ratio to FABRIK measured in the same run.
//
//   rosrun hand_ik hand_ik_bench_fabrik [--cases N] [--seed S]
//
// KDL details: LMA gets task weights (1,1,1,0,0,0) (position only) and no joint limits
// (it has none); NR_JL has the limits but no position-only mode, so its chain ends in a
// zero-length spherical wrist (RotX, RotY, RotZ, unlimited) and it is asked for the
// target position with identity orientation; its iterations are counted as calls of its
// velocity solver (ChainIkSolverVel_pinv). Times include only the solve call.

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/chainiksolverpos_nr_jl.hpp>
#include <kdl/chainiksolvervel_pinv.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "hand_ik/fabrik/fabrik.hpp"

namespace {

namespace fabrik = hand_ik::fabrik;
using fabrik::Vec3;
using Clock = std::chrono::steady_clock;

constexpr double kPi = 3.141592653589793;

// ---------------------------------------------------------------------- chain models

/// A revolute model both sides can build: FABRIK's positions chain and KDL's chain.
struct Model {
  std::string name;
  int bones = 0;
  std::vector<double> length;        // per bone
  int dofs_per_bone = 1;             // 1: RotZ (planar hinge); 2: RotZ then RotY
  std::vector<double> q_min, q_max;  // per DOF (planar hinge only)
  bool limited = false;
  KDL::Chain kdl;        // the equivalent revolute chain
  KDL::Chain kdl_wrist;  // the same + spherical wrist (for NR_JL)

  int dofs() const { return bones * dofs_per_bone; }
};

Model makeFinger() {
  Model m;
  m.name = "finger";
  m.bones = 3;
  m.length = {0.045, 0.025, 0.020};
  m.dofs_per_bone = 1;
  m.q_min = {-0.35, 0.0, 0.0};
  m.q_max = {1.57, 1.9, 1.4};
  m.limited = true;
  for (int i = 0; i < 3; ++i) {
    m.kdl.addSegment(
        KDL::Segment(KDL::Joint(KDL::Joint::RotZ), KDL::Frame(KDL::Vector(m.length[i], 0, 0))));
  }
  return m;
}

Model makeTenBone() {
  Model m;
  m.name = "10-bone 3D";
  m.bones = 10;
  m.length.assign(10, 0.1);
  m.dofs_per_bone = 2;
  for (int i = 0; i < 10; ++i) {
    m.kdl.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::RotZ), KDL::Frame::Identity()));
    m.kdl.addSegment(
        KDL::Segment(KDL::Joint(KDL::Joint::RotY), KDL::Frame(KDL::Vector(m.length[i], 0, 0))));
  }
  return m;
}

void addWrist(Model& m) {
  m.kdl_wrist = m.kdl;
  m.kdl_wrist.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::RotX)));
  m.kdl_wrist.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::RotY)));
  m.kdl_wrist.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::RotZ)));
}

/// Joint positions (root..tip) of the model at joint values q, via KDL's FK.
std::vector<Vec3> jointPositions(const Model& m, const KDL::JntArray& q) {
  KDL::ChainFkSolverPos_recursive fk(m.kdl);
  std::vector<Vec3> p{Vec3::Zero()};
  for (int b = 0; b < m.bones; ++b) {
    KDL::Frame f;
    fk.JntToCart(q, f, (b + 1) * m.dofs_per_bone);
    p.push_back(Vec3(f.p.x(), f.p.y(), f.p.z()));
  }
  return p;
}

Vec3 tip(const Model& m, const KDL::JntArray& q) {
  return jointPositions(m, q).back();
}

bool inLimits(const Model& m, const KDL::JntArray& q, double slack) {
  if (!m.limited) return true;
  for (int j = 0; j < m.dofs(); ++j) {
    if (q(j) < m.q_min[j] - slack || q(j) > m.q_max[j] + slack) return false;
  }
  return true;
}

fabrik::Chain fabrikChain(const Model& m, const std::vector<Vec3>& pose) {
  fabrik::Chain c(pose);
  if (m.limited) {
    for (int b = 0; b < m.bones; ++b) {
      c.setHinge(b, fabrik::HingeLimit{Vec3::UnitZ(), m.q_min[b], m.q_max[b]});
    }
    if (!c.setReferenceDirection(Vec3::UnitX())) std::abort();
  }
  return c;
}

/// FABRIK-side joint limits check: flexion angles of a hinge chain.
bool inLimits(const Model& m, const fabrik::Chain& c, double slack) {
  if (!m.limited) return true;
  for (int b = 0; b < m.bones; ++b) {
    const double a = c.flexionAngle(b);
    if (a < m.q_min[b] - slack || a > m.q_max[b] + slack) return false;
  }
  return true;
}

// -------------------------------------------------------------------------- solvers

/// ChainIkSolverVel_pinv that counts its calls (= NR_JL iterations).
class CountingVel : public KDL::ChainIkSolverVel {
 public:
  explicit CountingVel(const KDL::Chain& chain) : inner_(chain) {}
  int CartToJnt(const KDL::JntArray& q, const KDL::Twist& v, KDL::JntArray& qdot) override {
    ++calls;
    return inner_.CartToJnt(q, v, qdot);
  }
  int CartToJnt(const KDL::JntArray&, const KDL::FrameVel&, KDL::JntArrayVel&) override {
    return -1;
  }
  void updateInternalDataStructures() override { inner_.updateInternalDataStructures(); }
  int calls = 0;

 private:
  KDL::ChainIkSolverVel_pinv inner_;
};

struct Sample {
  bool success = false;
  bool in_limits = true;
  int iterations = 0;
  double seconds = 0.0;
  double distance = 0.0;  // final tip-to-target distance [m]
};

struct Stats {
  std::string solver;
  std::vector<Sample> samples;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  return v[k];
}

/// One scenario: `n` problems; problem k has a target and a start (joint values) unless
/// `tracking`, where every solver continues from its own previous solution.
struct Scenario {
  std::string title;
  Model model;
  std::vector<Vec3> targets;
  KDL::JntArray start;  // cold start of every problem (or of the first frame)
  bool tracking = false;
  double success_distance = 0.0;
  int max_iterations = 0;
  std::vector<KDL::JntArray> q_of_target;  // the joint values a target was made from
};

std::vector<Stats> run(const Scenario& s) {
  const Model& m = s.model;
  const int n = static_cast<int>(s.targets.size());
  const double tol = s.success_distance;
  fabrik::StopRules rules;
  rules.tolerance = tol;
  rules.max_iterations = s.max_iterations;
  rules.min_change = 1e-12;
  const std::vector<Vec3> start_pose = jointPositions(m, s.start);
  double reach = 0.0;
  for (double l : m.length) reach += l;
  fabrik::DlsParams dls;  // scaled to the chain: damping 1%, step clamp 20% of the reach
  dls.damping = 0.01 * reach;
  dls.max_step = 0.2 * reach;

  std::vector<Stats> out;
  // --- our three solvers on the positions chain
  const char* names[3] = {"FABRIK", "CCD", "DLS"};
  for (int solver = 0; solver < 3; ++solver) {
    Stats st{names[solver], {}};
    fabrik::Chain chain = fabrikChain(m, start_pose);
    for (int k = 0; k < n; ++k) {
      if (!s.tracking && !chain.setPose(start_pose.data(), chain.size())) std::abort();
      const auto t0 = Clock::now();
      const fabrik::Result r = solver == 0   ? fabrik::solve(chain, s.targets[k], rules)
                               : solver == 1 ? fabrik::solveCcd(chain, s.targets[k], rules)
                                             : fabrik::solveDls(chain, s.targets[k], rules, dls);
      const auto t1 = Clock::now();
      Sample x;
      x.seconds = std::chrono::duration<double>(t1 - t0).count();
      x.iterations = r.iterations;
      x.distance = (chain.effector() - s.targets[k]).norm();
      x.success = x.distance <= tol;
      x.in_limits = inLimits(m, chain, 1e-9);
      st.samples.push_back(x);
    }
    out.push_back(st);
  }
  // --- KDL LMA: position-only weights, no joint limits
  {
    Stats st{"KDL LMA", {}};
    Eigen::Matrix<double, 6, 1> weights;
    weights << 1, 1, 1, 0, 0, 0;
    KDL::ChainIkSolverPos_LMA lma(m.kdl, weights, tol, s.max_iterations);
    KDL::JntArray q = s.start;
    KDL::JntArray q_out(m.dofs());
    for (int k = 0; k < n; ++k) {
      if (!s.tracking) q = s.start;
      const KDL::Frame goal(KDL::Vector(s.targets[k].x(), s.targets[k].y(), s.targets[k].z()));
      const auto t0 = Clock::now();
      lma.CartToJnt(q, goal, q_out);
      const auto t1 = Clock::now();
      q = q_out;
      Sample x;
      x.seconds = std::chrono::duration<double>(t1 - t0).count();
      x.iterations = lma.lastNrOfIter;
      x.success = (tip(m, q_out) - s.targets[k]).norm() <= tol;
      x.in_limits = inLimits(m, q_out, 1e-9);
      st.samples.push_back(x);
    }
    out.push_back(st);
  }
  // --- KDL NR_JL: joint limits, spherical wrist for a position-only goal
  {
    Stats st{"KDL NR_JL", {}};
    const int nw = m.dofs() + 3;
    KDL::JntArray q_min(nw), q_max(nw);
    for (int j = 0; j < nw; ++j) {
      const bool arm = j < m.dofs() && m.limited;
      q_min(j) = arm ? m.q_min[j] : -1e3;
      q_max(j) = arm ? m.q_max[j] : 1e3;
    }
    KDL::ChainFkSolverPos_recursive fk(m.kdl_wrist);
    CountingVel vel(m.kdl_wrist);
    // NR_JL compares each twist component with eps: eps = tol / sqrt(3) bounds the
    // position error norm by tol.
    KDL::ChainIkSolverPos_NR_JL nr(m.kdl_wrist, q_min, q_max, fk, vel, s.max_iterations,
                                   tol / std::sqrt(3.0));
    KDL::JntArray start(nw);
    for (int j = 0; j < m.dofs(); ++j) start(j) = s.start(j);
    KDL::JntArray q = start;
    KDL::JntArray q_out(nw);
    KDL::JntArray q_arm(m.dofs());
    for (int k = 0; k < n; ++k) {
      if (!s.tracking) q = start;
      const KDL::Frame goal(KDL::Vector(s.targets[k].x(), s.targets[k].y(), s.targets[k].z()));
      vel.calls = 0;
      const auto t0 = Clock::now();
      nr.CartToJnt(q, goal, q_out);
      const auto t1 = Clock::now();
      q = q_out;
      for (int j = 0; j < m.dofs(); ++j) q_arm(j) = q_out(j);
      Sample x;
      x.seconds = std::chrono::duration<double>(t1 - t0).count();
      x.iterations = vel.calls;
      x.success = (tip(m, q_arm) - s.targets[k]).norm() <= tol;
      x.in_limits = inLimits(m, q_arm, 1e-9);
      st.samples.push_back(x);
    }
    out.push_back(st);
  }
  return out;
}

/// Lists the targets FABRIK missed, with the joint values they were made from.
void printMisses(const Scenario& s, const Stats& fabrik_stats) {
  for (std::size_t k = 0; k < fabrik_stats.samples.size(); ++k) {
    if (fabrik_stats.samples[k].success || k >= s.q_of_target.size()) continue;
    std::printf("FABRIK miss: target %zu from q =", k);
    for (unsigned j = 0; j < s.q_of_target[k].rows(); ++j) {
      std::printf(" %.3f", s.q_of_target[k](j));
    }
    std::printf(", %d iterations, ends %.3f mm away (limits", fabrik_stats.samples[k].iterations,
                fabrik_stats.samples[k].distance * 1e3);
    for (int j = 0; j < s.model.dofs() && s.model.limited; ++j) {
      std::printf(" [%.2f, %.2f]", s.model.q_min[j], s.model.q_max[j]);
    }
    std::printf(")\n");
  }
}

void print(const Scenario& s, const std::vector<Stats>& all) {
  std::printf("\n%s\n", s.title.c_str());
  std::printf("%zu targets, success = tip within %.3g mm%s\n", s.targets.size(),
              s.success_distance * 1e3, s.model.limited ? " (in-limits reported apart)" : "");
  std::printf(
      "| solver | success | in limits | iter mean | iter median | iter p99 | time median [us] | "
      "time p99 [us] | time ratio to FABRIK |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  double fabrik_median = 0.0;
  for (const Stats& st : all) {
    std::vector<double> it, t;
    int ok = 0, lim = 0;
    for (const Sample& x : st.samples) {
      it.push_back(x.iterations);
      t.push_back(x.seconds * 1e6);
      ok += x.success ? 1 : 0;
      lim += x.in_limits ? 1 : 0;
    }
    const double med = percentile(t, 0.5);
    if (st.solver == "FABRIK") fabrik_median = med;
    const double n = static_cast<double>(st.samples.size());
    double it_sum = 0.0;
    for (double v : it) it_sum += v;
    std::printf(
        "| %s | %.2f%% | %s | %.2f | %.0f | %.0f | %.2f | %.2f | %.1f |\n", st.solver.c_str(),
        100.0 * ok / n,
        s.model.limited ? (std::to_string(100.0 * lim / n).substr(0, 6) + "%").c_str() : "n/a",
        it_sum / n, percentile(it, 0.5), percentile(it, 0.99), med, percentile(t, 0.99),
        med / fabrik_median);
  }
}

KDL::JntArray uniformQ(const Model& m, std::mt19937_64& rng, double lo, double hi) {
  KDL::JntArray q(m.dofs());
  for (int j = 0; j < m.dofs(); ++j) {
    const double a = m.limited ? m.q_min[j] : lo;
    const double b = m.limited ? m.q_max[j] : hi;
    q(j) = std::uniform_real_distribution<double>(a, b)(rng);
  }
  return q;
}

}  // namespace

int main(int argc, char** argv) {
  int cases = 2000;
  unsigned long seed = 20261213;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::printf(
          "usage: hand_ik_bench_fabrik [--cases N] [--seed S]\n"
          "FABRIK vs CCD, DLS, KDL LMA and KDL NR_JL on (a) a limited finger, (b) a "
          "free 10-bone chain, (c) 1000-frame tracking. Prints markdown tables.\n");
      return 0;
    }
    if (!std::strcmp(argv[i], "--cases") && i + 1 < argc) cases = std::atoi(argv[++i]);
    if (!std::strcmp(argv[i], "--seed") && i + 1 < argc)
      seed = std::strtoul(argv[++i], nullptr, 10);
  }
  if (cases <= 0) {
    std::fprintf(stderr, "--cases must be positive\n");
    return 2;
  }
  std::mt19937_64 rng(seed);

  // (a) finger, cold start at a slightly flexed rest pose, targets from random angles.
  Scenario a;
  a.title = "(a) finger: 3 bones, planar hinges with flexion limits, cold start";
  a.model = makeFinger();
  addWrist(a.model);
  a.start = KDL::JntArray(3);
  for (int j = 0; j < 3; ++j) a.start(j) = 0.1;
  for (int k = 0; k < cases; ++k) {
    a.q_of_target.push_back(uniformQ(a.model, rng, 0, 0));
    a.targets.push_back(tip(a.model, a.q_of_target.back()));
  }
  a.success_distance = 1e-4;
  a.max_iterations = 500;

  // (b) 10 bones of 0.1 m, universal joints, targets from random joint values in +-1.2 rad.
  Scenario b;
  b.title = "(b) FABRIK paper test: unconstrained 10-bone 3D chain, cold start";
  b.model = makeTenBone();
  addWrist(b.model);
  b.start = KDL::JntArray(b.model.dofs());
  for (int j = 0; j < b.model.dofs(); ++j) b.start(j) = 0.1;
  for (int k = 0; k < cases / 2; ++k) {
    b.targets.push_back(tip(b.model, uniformQ(b.model, rng, -1.2, 1.2)));
  }
  b.success_distance = 1e-3 * 1.0;  // 1e-3 of the chain length (1 m)
  b.max_iterations = 500;

  // (c) tracking: the finger's joints follow smooth sinusoids inside their limits.
  Scenario c;
  c.title = "(c) tracking: finger, smooth 1000-frame path, warm-started";
  c.model = makeFinger();
  addWrist(c.model);
  c.tracking = true;
  c.success_distance = 1e-4;
  c.max_iterations = 500;
  const double freq[3] = {2.0, 3.0, 5.0};
  double peak_step = 0.0;
  Vec3 previous = Vec3::Zero();
  for (int f = 0; f < 1000; ++f) {
    KDL::JntArray q(3);
    for (int j = 0; j < 3; ++j) {
      const double mid = 0.5 * (c.model.q_min[j] + c.model.q_max[j]);
      const double amp = 0.4 * (c.model.q_max[j] - c.model.q_min[j]);
      q(j) = mid + amp * std::sin(2.0 * kPi * freq[j] * f / 1000.0 + j);
    }
    if (f == 0) c.start = q;
    const Vec3 t = tip(c.model, q);
    if (f > 0) peak_step = std::max(peak_step, (t - previous).norm());
    previous = t;
    c.targets.push_back(t);
  }
  c.title += " (largest tip step " + std::to_string(peak_step * 1e3).substr(0, 4) + " mm/frame)";

  std::printf("hand_ik_bench_fabrik: seed %lu, cases %d\n", seed, cases);
  for (const Scenario* s : {&a, &b, &c}) {
    const std::vector<Stats> stats = run(*s);
    print(*s, stats);
    printMisses(*s, stats.front());
  }
  return 0;
}
