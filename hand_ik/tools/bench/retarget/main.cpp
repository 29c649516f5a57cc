// hand_ik_bench_retarget: time per frame of hand_ik::retarget's solver against NLopt's
// SLSQP (as dex-retargeting solves it: warm-started from the last frame, analytic gradient,
// joint bounds) on the same objective, measured in the same run, on simulated human hands.
// Per frame both solve the identical problem (the same human hand and the same last frame:
// ours), so their objective values compare frame by frame.
//
// Usage: hand_ik_bench_retarget [--robot-hands DIR] [--duration S] [--repeats N]
//   --robot-hands DIR  folder with mia_hand_description/ (default: <source>/../shared/data/
//                      robot_hands); the Mia hand is skipped when absent
//   --duration S       simulated seconds per hand at 100 Hz (default 20)
//   --repeats N        solves timed per frame and solver; the median is kept (default 3)
#include <nlopt.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "common/retarget_sim.hpp"
#include "hand_ik/retarget/retargeter.hpp"

namespace {

using hand_ik::retarget::HumanHand;
using hand_ik::retarget::kMaxActuated;
using hand_ik::retarget::Mapping;
using hand_ik::retarget::Retargeter;
using hand_ik::retarget::RobotModel;
using Clock = std::chrono::steady_clock;

struct Case {
  std::string name;
  std::string urdf;
  std::string mapping;
  bool strip_couplings{false};
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1.0 - f) + v[i + 1] * f : v[i];
}

struct NloptProblem {
  Retargeter* evaluator;
  const HumanHand* human;
  const double* previous;
  long evaluations;
};

double nloptObjective(unsigned n, const double* x, double* grad, void* data) {
  auto* p = static_cast<NloptProblem*>(data);
  ++p->evaluations;
  double g[kMaxActuated];
  const double e = p->evaluator->objectiveAndGradient(*p->human, x, p->previous, g);
  if (grad != nullptr) {
    for (unsigned i = 0; i < n; ++i) grad[i] = g[i];
  }
  return e;
}

double medianOfRepeats(int repeats, const std::function<void()>& f) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    f();
    t.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return quantile(t, 0.5);
}

void runCase(const Case& c, const std::vector<HumanHand>& hands, int repeats) {
  Mapping mapping = hand_ik::retarget::loadMapping(c.mapping);
  if (c.strip_couplings) mapping.couplings.clear();
  const RobotModel robot = RobotModel::fromUrdfFile(c.urdf, mapping.root_link, mapping.couplings);
  const int n = robot.actuatedCount();
  Retargeter ours(robot, mapping);
  Mapping gn_only_mapping = mapping;
  gn_only_mapping.solver.use_fabrik = false;
  Retargeter evaluator(robot, mapping);

  nlopt_opt opt = nlopt_create(NLOPT_LD_SLSQP, static_cast<unsigned>(n));
  std::vector<double> lo(static_cast<std::size_t>(n)), hi(static_cast<std::size_t>(n));
  for (int a = 0; a < n; ++a) {
    lo[static_cast<std::size_t>(a)] = robot.actuatedLower(a);
    hi[static_cast<std::size_t>(a)] = robot.actuatedUpper(a);
  }
  nlopt_set_lower_bounds(opt, lo.data());
  nlopt_set_upper_bounds(opt, hi.data());
  // dex-retargeting's stop rules: ftol_abs 1e-6 (on its Huber objective in m), 300
  // evaluations; ours is a sum of squares in m^2, so the same 1e-6 m residual is 1e-12.
  nlopt_set_ftol_abs(opt, 1e-12);
  nlopt_set_maxeval(opt, 300);

  std::vector<double> t_ours, t_nlopt, e_ours, e_nlopt, rel, evals, iters;
  int nlopt_better = 0, ours_better = 0, nlopt_failed = 0;
  std::array<double, kMaxActuated> prev{};
  bool have_prev = false;
  std::vector<double> x(static_cast<std::size_t>(n));
  for (const HumanHand& h : hands) {
    // Ours: time `repeats` solves of this frame from the same state (a copy each time).
    const Retargeter start = ours;
    double t = 0.0;
    {
      std::vector<double> ts;
      for (int r = 0; r < repeats; ++r) {
        Retargeter trial = start;
        const auto t0 = Clock::now();
        (void)trial.update(h);
        ts.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
      }
      t = quantile(ts, 0.5);
    }
    const auto& r = ours.update(h);
    const double* previous = have_prev ? prev.data() : nullptr;
    const double eo = evaluator.objective(h, r.x.data(), previous);

    // NLopt on the same problem, warm-started from the same last frame.
    NloptProblem problem{&evaluator, &h, previous, 0};
    nlopt_set_min_objective(opt, nloptObjective, &problem);
    double en = 0.0;
    nlopt_result status = NLOPT_SUCCESS;
    const double tn = medianOfRepeats(repeats, [&] {
      for (int a = 0; a < n; ++a) {
        const double s = have_prev ? prev[static_cast<std::size_t>(a)]
                                   : start.last().x[static_cast<std::size_t>(a)];
        x[static_cast<std::size_t>(a)] =
            std::clamp(s, lo[static_cast<std::size_t>(a)], hi[static_cast<std::size_t>(a)]);
      }
      problem.evaluations = 0;
      status = nlopt_optimize(opt, x.data(), &en);
    });
    if (status < 0) ++nlopt_failed;
    if (have_prev) {  // the cold first frame is not a per-frame figure
      t_ours.push_back(t);
      t_nlopt.push_back(tn);
      e_ours.push_back(eo);
      e_nlopt.push_back(en);
      rel.push_back((eo - en) / std::max(en, 1e-15));
      evals.push_back(static_cast<double>(problem.evaluations));
      iters.push_back(r.iterations);
      if (en < eo * (1.0 - 1e-3)) ++nlopt_better;
      if (eo < en * (1.0 - 1e-3)) ++ours_better;
    }
    for (int a = 0; a < n; ++a)
      prev[static_cast<std::size_t>(a)] = r.x[static_cast<std::size_t>(a)];
    have_prev = true;
  }
  nlopt_destroy(opt);

  // Gauss-Newton alone (no FABRIK stage), for the FABRIK stage's share.
  Retargeter gn(robot, gn_only_mapping);
  std::vector<double> t_gn;
  for (const HumanHand& h : hands) {
    const auto t0 = Clock::now();
    (void)gn.update(h);
    t_gn.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
  }
  t_gn.erase(t_gn.begin());

  int fabrik_fingers = 0;
  for (int f = 0; f < hand_ik::retarget::kFingers; ++f)
    fabrik_fingers += ours.fabrikFinger(f) ? 1 : 0;
  const double mo = quantile(t_ours, 0.5), mn = quantile(t_nlopt, 0.5);
  std::printf(
      "\n%s: %d joints, %d actuated variables, %d finger chain(s) with FABRIK, %zu frames\n",
      c.name.c_str(), robot.jointCount(), n, fabrik_fingers, t_ours.size());
  std::printf(
      "  ours (FABRIK + Gauss-Newton): median %.1f us, p90 %.1f us, max %.1f us; "
      "iterations median %.0f, max %.0f\n",
      1e6 * mo, 1e6 * quantile(t_ours, 0.9), 1e6 * quantile(t_ours, 1.0), quantile(iters, 0.5),
      quantile(iters, 1.0));
  std::printf("  Gauss-Newton alone:           median %.1f us, p90 %.1f us\n",
              1e6 * quantile(t_gn, 0.5), 1e6 * quantile(t_gn, 0.9));
  std::printf(
      "  NLopt SLSQP:                  median %.1f us, p90 %.1f us, max %.1f us; "
      "evaluations median %.0f, max %.0f; %d failed\n",
      1e6 * mn, 1e6 * quantile(t_nlopt, 0.9), 1e6 * quantile(t_nlopt, 1.0), quantile(evals, 0.5),
      quantile(evals, 1.0), nlopt_failed);
  std::printf("  speed-up (median NLopt / median ours): %.1fx\n", mn / mo);
  std::printf(
      "  objective (m^2): ours median %.3g, NLopt median %.3g; (ours - NLopt) / NLopt "
      "median %+.2e, p10 %+.2e, p90 %+.2e; NLopt lower by > 0.1 %% in %d frames, ours "
      "lower in %d\n",
      quantile(e_ours, 0.5), quantile(e_nlopt, 0.5), quantile(rel, 0.5), quantile(rel, 0.1),
      quantile(rel, 0.9), nlopt_better, ours_better);
}

}  // namespace

int main(int argc, char** argv) {
  std::string source = HAND_IK_SOURCE_DIR;
  std::string robot_hands = source + "/../shared/data/robot_hands";
  double duration = 20.0;
  int repeats = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf(
          "hand_ik_bench_retarget: per-frame time of hand_ik::retarget vs NLopt SLSQP on the\n"
          "same objective (same run, simulated human hands).\n"
          "Usage: hand_ik_bench_retarget [--robot-hands DIR] [--duration S] [--repeats N]\n");
      return 0;
    } else if (a == "--robot-hands" && i + 1 < argc) {
      robot_hands = argv[++i];
    } else if (a == "--duration" && i + 1 < argc) {
      duration = std::atof(argv[++i]);
    } else if (a == "--repeats" && i + 1 < argc) {
      repeats = std::atoi(argv[++i]);
    } else {
      std::fprintf(stderr, "hand_ik_bench_retarget: unknown argument '%s' (see --help)\n", argv[i]);
      return 2;
    }
  }
  if (!(duration > 0.0) || repeats < 1) {
    std::fprintf(stderr, "hand_ik_bench_retarget: --duration must be > 0 and --repeats >= 1\n");
    return 2;
  }
  const auto hands =
      hand_ik::tools::simulatedHands(source, "fist,pinch,spread,piano,wrist", duration);
  std::printf(
      "hand_ik_bench_retarget: %zu simulated frames at 100 Hz (fist, pinch, spread, "
      "piano, wrist), %d timed solves per frame and solver (median kept)\n",
      hands.size(), repeats);
  std::vector<Case> cases;
  const std::string mia = robot_hands + "/mia_hand_description/urdf/mia_hand.urdf";
  if (std::ifstream(mia).good()) {
    cases.push_back({"Mia hand", mia, source + "/config/retarget/mia_hand.yaml"});
  } else {
    std::printf("(Mia hand skipped: no %s)\n", mia.c_str());
  }
  cases.push_back({"Shadow hand stand-in (J1 = J2 couplings)",
                   source + "/test/data/retarget/shadow_hand_stand_in.urdf",
                   source + "/config/retarget/shadow_hand.yaml"});
  cases.push_back({"Shadow hand stand-in, couplings removed (fully actuated)",
                   source + "/test/data/retarget/shadow_hand_stand_in.urdf",
                   source + "/config/retarget/shadow_hand.yaml", true});
  cases.push_back({"Allegro hand stand-in",
                   source + "/test/data/retarget/allegro_hand_stand_in.urdf",
                   source + "/config/retarget/allegro_hand.yaml"});
  for (const Case& c : cases) runCase(c, hands, repeats);
  return 0;
}
