// hand_ik_bench_accuracy's pipeline (common/accuracy): a short simulated scenario is tracked
// and scored end to end. The tracker's output reaches the evaluator as posed: the palm row
// (hand_root from the output root) is within a few millimetres of the truth, the tips sit
// on their markers, every frame is matched; the scenario table names the issue's cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/JointState.h>

#include "common/accuracy.hpp"

namespace {

namespace fs = std::filesystem;

TEST(Accuracy, ShortScenarioIsTrackedAndScored) {
  hand_ik::tools::AccuracyScenario s;
  s.name = "test_flick";
  s.motions = "flick";
  s.layout = "glove";
  s.duration = 3.0;
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_test";
  const auto r = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
  EXPECT_EQ(r.frames, 301u);
  EXPECT_TRUE(r.report.has_ground_truth);
  EXPECT_EQ(r.report.matched_truth_frames, 301u);
  EXPECT_EQ(r.report.dropped_frames, 0u);
  EXPECT_EQ(r.report.tf_lookup_failures, 0u);
  const auto& palm = r.report.rows[hand_ik::tools::kPalmRow];
  const auto& overall = r.report.rows[hand_ik::tools::kOverallRow];
  EXPECT_LT(palm.joint_centre_error.rms(), 0.003);
  EXPECT_GT(overall.joint_centre_error.rms(), 0.0);
  EXPECT_GT(overall.tipFractionWithin(1e-3), 0.8);
  EXPECT_EQ(r.report.markers.size(), 5u);   // the glove's *_middle markers are scored
  EXPECT_FALSE(fs::exists(work / s.name));  // bags removed without keep

  std::set<std::string> names;
  for (const auto& a : hand_ik::tools::standardScenarios("")) names.insert(a.name);
  for (const char* n : {"seed_grasp", "glove_grasp", "seed_flick", "seed_occluded"}) {
    EXPECT_EQ(names.count(n), 1u) << n;
  }
  EXPECT_EQ(names.count("real_glove"), 0u);  // no recording given
  std::ostringstream table;
  hand_ik::tools::printAccuracyTable(table, {r});
  EXPECT_NE(table.str().find("test_flick"), std::string::npos);
  fs::remove_all(work);
}

// The simulator's settings (hand_ik_bench_accuracy --sim-noise, --declared-noise,
// --grasp-ratio, --grasp-thumb-ratio) reach the simulation and the tracker: 5 s of glove
// grasps, exact markers declared near-exact, is tracked closer than with the issue's 0.5 mm;
// with the grasps' ratios fixed at the tracker's coupling (2/3, thumb 1/2) closer still
// (the drawn ratios' mirror-branch choices gone), the simulated thumb then at IP = MCP / 2. Such a
// run prints its goals without a verdict; a noise of 0 declared as 0 is refused naming the
// tracker's parameter.
TEST(Accuracy, SimulatedConditionsReachTheSimulatorAndTheTracker) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_conditions";
  hand_ik::tools::AccuracyScenario s;
  s.name = "glove_grasp";
  s.motions = "grasp";
  s.layout = "glove";
  s.duration = 5.0;
  const hand_ik::hand::TrackerParams p;
  auto rmse = [&](const hand_ik::tools::AccuracyScenario& a) {
    const auto r = hand_ik::tools::runScenario(a, p, work.string());
    std::ostringstream table;
    hand_ik::tools::printAccuracyTable(table, {r});
    EXPECT_EQ(table.str().find("not the issue's conditions") == std::string::npos,
              a.issueConditions())
        << table.str();
    return r.report.rows[hand_ik::tools::kOverallRow].joint_centre_error.rms();
  };
  // The issue's conditions given explicitly are still the issue's; anything else is not.
  {
    hand_ik::tools::AccuracyScenario given = s;
    given.declared_noise = hand_ik::tools::kAccuracyNoise;
    given.grasp_ratio = std::pair{0.3, 1.0};
    given.grasp_thumb_ratio = std::pair{0.2, 1.0};
    EXPECT_TRUE(given.issueConditions());
    given.grasp_thumb_ratio = std::pair{0.2, 0.9};
    EXPECT_FALSE(given.issueConditions());
  }
  const double issue = rmse(s);
  hand_ik::tools::AccuracyScenario exact = s;
  exact.noise_sigma = 0.0;
  exact.declared_noise = 1e-5;
  const double exact_markers = rmse(exact);
  exact.grasp_ratio = std::pair{2.0 / 3.0, 2.0 / 3.0};
  exact.grasp_thumb_ratio = std::pair{0.5, 0.5};
  const double exact_ratios = rmse(exact);
  std::printf(
      "glove grasps, 5 s: joint-centre RMSE %.3f mm (0.5 mm noise), %.3f mm (exact "
      "markers), %.3f mm (and the tracker's ratios)\n",
      issue * 1e3, exact_markers * 1e3, exact_ratios * 1e3);
  EXPECT_LT(exact_markers, issue);
  EXPECT_LT(exact_ratios, 0.5 * exact_markers);
  EXPECT_LT(exact_ratios, 1e-4);
  // The thumb's range reaches the simulator too (its tracking error hardly depends on it):
  // the simulated truth's IP / MCP, read from the kept input bag, is the fixed 1/2, and
  // spread over the simulator's range when drawn.
  auto thumbRatios = [&](const hand_ik::tools::AccuracyScenario& a) {
    (void)hand_ik::tools::runScenario(a, p, work.string(), true);
    rosbag::Bag bag((work / a.name / "input.bag").string(), rosbag::bagmode::Read);
    std::pair<double, double> range{1e9, -1e9};
    for (const rosbag::MessageInstance& m :
         rosbag::View(bag, rosbag::TopicQuery("/ground_truth/joint_states"))) {
      const auto js = m.instantiate<sensor_msgs::JointState>();
      double mcp = 0.0, ip = 0.0;
      for (std::size_t j = 0; j < js->name.size(); ++j) {
        if (js->name[j].find("thumb_mcp") != std::string::npos) mcp = js->position[j];
        if (js->name[j].find("thumb_ip") != std::string::npos) ip = js->position[j];
      }
      if (std::abs(mcp) < 0.01) continue;  // rad: the first 5 s hold the thumb near its rest
      range.first = std::min(range.first, ip / mcp);
      range.second = std::max(range.second, ip / mcp);
    }
    return range;
  };
  const auto fixed = thumbRatios(exact);
  EXPECT_NEAR(fixed.first, 0.5, 1e-6);
  EXPECT_NEAR(fixed.second, 0.5, 1e-6);
  hand_ik::tools::AccuracyScenario drawn = exact;
  drawn.grasp_thumb_ratio.reset();
  const auto spread = thumbRatios(drawn);
  EXPECT_GT(spread.second - spread.first, 0.2) << spread.first << " .. " << spread.second;
  hand_ik::tools::AccuracyScenario undeclared = s;
  undeclared.noise_sigma = 0.0;
  try {
    (void)hand_ik::tools::runScenario(undeclared, p, work.string());
    ADD_FAILURE() << "a noise of 0 declared as 0 was tracked";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("solver/marker_noise"), std::string::npos) << e.what();
  }
  fs::remove_all(work);
}

// The issue's occluded closure (hand_ik_bench_accuracy's seed_occluded and glove_occluded:
// a fist closing with each tip in turn hidden for 40 frames): at every gap's end the
// fingertip is within 10 mm of the truth, the hidden finger having closed with the others.
TEST(Accuracy, OccludedClosureEndsNearTheTruth) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_occluded";
  for (const auto& s : hand_ik::tools::standardScenarios("")) {
    if (s.name != "seed_occluded" && s.name != "glove_occluded") continue;
    const auto r = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
    const auto& overall = r.report.rows[hand_ik::tools::kOverallRow];
    EXPECT_EQ(overall.gaps, 5u) << s.name;
    EXPECT_LE(overall.gap_end_error.maxOrNaN(), 0.010) << s.name;
    for (int f = 0; f < hand_ik::tools::kToolFingers; ++f) {
      EXPECT_EQ(r.report.rows[static_cast<std::size_t>(f)].gaps, 1u) << s.name << " finger " << f;
    }
  }
  fs::remove_all(work);
}

// The tracker issue's flick goal: hand_ik_bench_accuracy's seed_flick (fingers extending in
// 60-80 ms, seed layout) within 3.5 mm joint-centre RMSE, its largest joint-centre error
// within 30 mm and its tips on their markers (measured 3.05 mm, 18.8 mm, 99.3 %). Under a
// 2 m/s joint-speed cap the flicks trailed their markers: 4.99 mm, 89.8 mm, 97.8 %.
TEST(Accuracy, FlicksAreFollowed) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_flick";
  int scenarios = 0;
  for (const auto& s : hand_ik::tools::standardScenarios("")) {
    if (s.name != "seed_flick") continue;
    const auto r = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
    const auto& overall = r.report.rows[hand_ik::tools::kOverallRow];
    EXPECT_LE(overall.joint_centre_error.rms(), 0.0035);
    EXPECT_LE(overall.joint_centre_error.maxOrNaN(), 0.030);
    // Followed, not trailing: the tips within what a converged finger claims (the flexion
    // filter's, converged_residual + 3 sigma of the tip's distance, sqrt(2) x 0.5 mm). Not
    // within 1 mm: with 0.5 mm noise per axis the true tip is within 1 mm of its marker in
    // only 75 % of this scenario's frames (hand_ik_eval on the truth).
    const hand_ik::hand::TrackerParams p;
    EXPECT_GE(overall.tipFractionWithin(p.solver.converged_residual +
                                        3.0 * std::sqrt(2.0) * p.solver.marker_noise),
              0.99);
    ++scenarios;
  }
  EXPECT_EQ(scenarios, 1);
  fs::remove_all(work);
}

// Constraints never create what they forbid: on the simulated fist closures (whose truth
// violates no constraint), self-collision (along flexion, else by the least abduction
// change) leaves no capsule overlap in any frame, adds no violated frame to those of the
// tracker without it, and moves no tip off its marker nor a joint centre further from the
// truth.
TEST(Accuracy, SelfCollisionNeverAddsViolations) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_collision";
  for (const auto& s : hand_ik::tools::standardScenarios("")) {
    if (s.name != "seed_occluded" && s.name != "glove_occluded") continue;
    hand_ik::hand::TrackerParams off_params;
    off_params.constraints.self_collision = false;
    const auto on = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
    const auto off = hand_ik::tools::runScenario(s, off_params, work.string());
    const auto& von = on.report.violations;
    const auto& voff = off.report.violations;
    EXPECT_EQ(von.any.truth, 0u) << s.name;
    EXPECT_LE(von.any.output_only, voff.any.output_only) << s.name;
    EXPECT_LE(von.transdigital.output_only, voff.transdigital.output_only) << s.name;
    EXPECT_LT(von.self_collision.output_only, voff.self_collision.output_only) << s.name;
    EXPECT_EQ(von.self_collision.output_only, 0u) << s.name;
    const auto& ron = on.report.rows[hand_ik::tools::kOverallRow];
    const auto& roff = off.report.rows[hand_ik::tools::kOverallRow];
    EXPECT_LE(ron.joint_centre_error.rms(), roff.joint_centre_error.rms() + 1e-4) << s.name;
    EXPECT_GE(ron.tipFractionWithin(1e-3), roff.tipFractionWithin(1e-3) - 1e-3) << s.name;
  }
  fs::remove_all(work);
}

// The palm filter (on by default; docs/method.md, step 2 "Palm filter") against each
// frame's rigid fit (palm_acceleration 0): on the glove's grasps, whose three closely spaced
// palm markers turn every finger root, it lowers the joint-centre error and the spurious
// jumps; on the swings (the wrist at up to 18 m/s^2, beyond the filter's model) it is no
// worse, the gate restarting it where the palm moves faster than it admits; the swings are
// judged over three simulator seeds, summed. The seed layout's spurious jumps are switches
// of the coupled solve's side, which move by a few when anything upstream moves by a little:
// on seed_swing the filter's lag costs some (measured 15 filtered against 14 off over seeds
// 1-3, 29 against 24 over seeds 1-6, since the coupled solve's reach slack took most of the
// others away): held to at most 3 more than off.
TEST(Accuracy, PalmFilterHelpsTheGloveAndIsNoWorseOnFastPalmMotion) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_palm";
  hand_ik::hand::TrackerParams off_params;
  off_params.continuity.palm_acceleration = 0.0;
  ASSERT_GT(hand_ik::hand::TrackerParams{}.continuity.palm_acceleration, 0.0);
  for (const auto& standard : hand_ik::tools::standardScenarios("")) {
    if (standard.name != "glove_grasp" && standard.name != "seed_swing" &&
        standard.name != "glove_swing")
      continue;
    const bool swing = standard.name != "glove_grasp";
    double on_square = 0.0;
    double off_square = 0.0;
    double on_frames = 0.0;
    double off_frames = 0.0;
    std::size_t on_spurious = 0;
    std::size_t off_spurious = 0;
    for (std::uint64_t seed = 1; seed <= (swing ? 3u : 1u); ++seed) {
      auto s = standard;
      s.seed = seed;
      const auto on = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
      const auto off = hand_ik::tools::runScenario(s, off_params, work.string());
      const auto& ron = on.report.rows[hand_ik::tools::kOverallRow];
      const auto& roff = off.report.rows[hand_ik::tools::kOverallRow];
      std::cout << s.name << " seed " << seed << ": joint-centre RMSE "
                << ron.joint_centre_error.rms() * 1e3 << " mm filtered, "
                << roff.joint_centre_error.rms() * 1e3 << " mm off; spurious " << ron.spurious_jumps
                << " / " << roff.spurious_jumps << "\n";
      on_square += std::pow(ron.joint_centre_error.rms(), 2) * static_cast<double>(on.frames);
      off_square += std::pow(roff.joint_centre_error.rms(), 2) * static_cast<double>(off.frames);
      on_frames += static_cast<double>(on.frames);
      off_frames += static_cast<double>(off.frames);
      on_spurious += ron.spurious_jumps;
      off_spurious += roff.spurious_jumps;
    }
    const double on_rms = std::sqrt(on_square / on_frames);
    const double off_rms = std::sqrt(off_square / off_frames);
    EXPECT_LE(on_rms, off_rms) << standard.name;
    EXPECT_LE(on_spurious, off_spurious + (standard.name == "seed_swing" ? 3u : 0u))
        << standard.name;
    if (!swing) {
      // measured 1.09 against 1.58 mm, 0 against 6 spurious jumps
      EXPECT_LT(on_rms, 0.85 * off_rms);
      EXPECT_LT(2 * on_spurious, off_spurious);
    }
  }
  fs::remove_all(work);
}

// The tracker issue's glove goal: hand_ik_bench_accuracy's glove_grasp (the glove's 13
// markers, its *_middle markers used; natural grasps, DIP/PIP drawn per finger and keyframe
// in [0.3, 1]) within 1.2 mm joint-centre RMSE and 6 mm at most, no constraint violated, no
// spurious jump, on the benchmark's simulator seed and two more (measured 0.90 / 0.90 /
// 0.91 mm, max 5.5 / 5.0 / 4.0 mm, 0 spurious). On the first, in the same run: without the
// motion prior of the bone-marker fit and the finger plane (docs/method.md, "Bone markers")
// 1.09 mm with 7.9 mm at most (the distal joint, which the markers fix worst near the mirror
// branches' meeting, jitters by up to 0.3 rad frame to frame); under the coupling prior's
// former 0.9 rad spread worse again (the prior is what the glove's markers leave the distal
// joint to). The third seed's largest error was 10.4 mm before the plane fit also started
// from its last frame's abduction: a curled little finger's plane from its tip alone was up
// to 2.4 rad off, and 4 Gauss-Newton steps from there did not come back.
TEST(Accuracy, GloveGraspsMeetTheGoal) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_glove";
  hand_ik::hand::TrackerParams wide;
  wide.constraints.coupling_spread = 0.9;
  hand_ik::hand::TrackerParams still;
  still.continuity.bone_fit_flexion_noise = 0.0;
  ASSERT_GT(hand_ik::hand::TrackerParams{}.continuity.bone_fit_flexion_noise, 0.0);
  int scenarios = 0;
  for (const auto& standard : hand_ik::tools::standardScenarios("")) {
    if (standard.name != "glove_grasp") continue;
    for (std::uint64_t seed : {standard.seed, standard.seed + 1, standard.seed + 2}) {
      auto s = standard;
      s.seed = seed;
      const auto r = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
      const auto& overall = r.report.rows[hand_ik::tools::kOverallRow];
      std::cout << s.name << " seed " << seed << ": joint-centre RMSE "
                << overall.joint_centre_error.rms() * 1e3 << " mm, max "
                << overall.joint_centre_error.maxOrNaN() * 1e3 << " mm, spurious "
                << overall.spurious_jumps;
      EXPECT_LE(overall.joint_centre_error.rms(), 0.0012) << seed;
      EXPECT_LE(overall.joint_centre_error.maxOrNaN(), 0.006) << seed;
      EXPECT_EQ(overall.spurious_jumps, 0u) << seed;
      EXPECT_EQ(r.report.violations.any.output_only, 0u) << seed;
      if (seed != standard.seed) {
        std::cout << "\n";
        continue;
      }
      const auto w = hand_ik::tools::runScenario(s, wide, work.string());
      const auto o = hand_ik::tools::runScenario(s, still, work.string());
      const auto& wide_overall = w.report.rows[hand_ik::tools::kOverallRow];
      const auto& still_overall = o.report.rows[hand_ik::tools::kOverallRow];
      std::cout << "; without the motion prior " << still_overall.joint_centre_error.rms() * 1e3
                << " mm, max " << still_overall.joint_centre_error.maxOrNaN() * 1e3
                << " mm; with a 0.9 rad coupling spread "
                << wide_overall.joint_centre_error.rms() * 1e3 << " mm, spurious "
                << wide_overall.spurious_jumps << "\n";
      EXPECT_LT(overall.joint_centre_error.rms(), wide_overall.joint_centre_error.rms());
      EXPECT_LT(overall.joint_centre_error.rms(), still_overall.joint_centre_error.rms());
      EXPECT_LT(overall.joint_centre_error.maxOrNaN(), still_overall.joint_centre_error.maxOrNaN());
      ++scenarios;
    }
  }
  EXPECT_EQ(scenarios, 1);
  fs::remove_all(work);
}

// The flexion filter (docs/method.md step 5) on the seed layout's grasps and contact
// postures: fewer spurious jumps than the per-frame coupled solve, measured in the same run,
// at no cost in joint-centre error. The tracker issue's goal of no spurious jump is missed:
// the counts are held to the measured 6 (seed_grasp) and 1 (seed_contact), plus 2, so that a
// regression shows (27 and 12 with the coupled solve's reach slack at a fixed 0.9 mm instead
// of 2 sigma of the target's distance).
TEST(Accuracy, FlexionFilterCutsTheSeedLayoutsFlips) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_flexion_filter";
  hand_ik::hand::TrackerParams off;
  off.continuity.flexion_noise = 0.0;
  int scenarios = 0;
  for (const auto& s : hand_ik::tools::standardScenarios("")) {
    if (s.name != "seed_grasp" && s.name != "seed_contact") continue;
    const auto r = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
    const auto o = hand_ik::tools::runScenario(s, off, work.string());
    const auto& on_row = r.report.rows[hand_ik::tools::kOverallRow];
    const auto& off_row = o.report.rows[hand_ik::tools::kOverallRow];
    std::cout << s.name << ": joint-centre RMSE " << on_row.joint_centre_error.rms() * 1e3
              << " mm, spurious " << on_row.spurious_jumps << "; filter off "
              << off_row.joint_centre_error.rms() * 1e3 << " mm, spurious "
              << off_row.spurious_jumps << "\n";
    EXPECT_LE(on_row.spurious_jumps * 10, off_row.spurious_jumps * 6) << s.name;
    EXPECT_LE(on_row.spurious_jumps, (s.name == "seed_grasp" ? 6u : 1u) + 2u) << s.name;
    EXPECT_LE(on_row.joint_centre_error.rms(), off_row.joint_centre_error.rms() + 5e-5) << s.name;
    EXPECT_EQ(r.report.violations.any.output_only, 0u) << s.name;
    ++scenarios;
  }
  EXPECT_EQ(scenarios, 2);
  fs::remove_all(work);
}

// Constraints never create what they forbid: on every simulated scenario (whose truth
// violates no constraint) the output keeps every URDF limit and every neighbouring pair's
// abduction difference within the transdigital bounds, in every frame.
TEST(Accuracy, AbductionConstraintsNeverViolatedWhereTheTruthIsNot) {
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_accuracy_transdigital";
  int scenarios = 0;
  for (const auto& s : hand_ik::tools::standardScenarios("")) {
    if (!s.simulated()) continue;
    const auto r = hand_ik::tools::runScenario(s, hand_ik::hand::TrackerParams{}, work.string());
    const auto& v = r.report.violations;
    EXPECT_EQ(v.any.truth, 0u) << s.name;
    EXPECT_GT(v.transdigital.frames, 1000u) << s.name;
    EXPECT_EQ(v.transdigital.output_only, 0u) << s.name;
    EXPECT_EQ(v.joint_limits.output_only, 0u) << s.name;
    ++scenarios;
  }
  EXPECT_GE(scenarios, 10);
  fs::remove_all(work);
}

}  // namespace
