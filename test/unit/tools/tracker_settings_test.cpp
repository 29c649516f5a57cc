// The tools' tracker parameters by path (common/tracker_settings): settings and YAML files
// reach the right field, the user-facing parameters' and the internal settings', bad ones are
// refused naming the parameter, and hand_ik_bench_accuracy runs with them and says which it
// used.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>

#include "common/tracker_settings.hpp"
#include "common/urdf_tree.hpp"

namespace {

namespace fs = std::filesystem;
using hand_ik::hand::TrackerParams;
using hand_ik::tools::ToolConfigError;

std::string thrown(const std::function<void()>& f) {
  try {
    f();
  } catch (const ToolConfigError& e) {
    return e.what();
  }
  return "no exception";
}

TEST(TrackerSettings, SetsTheFieldOfEachPath) {
  TrackerParams p;
  hand_ik::tools::setTrackerParameters(
      p, "continuity/max_joint_speed=2, ~constraints/self_collision=false,solver/max_iterations=7");
  EXPECT_EQ(p.continuity.max_joint_speed, 2.0);
  EXPECT_FALSE(p.constraints.self_collision);
  EXPECT_EQ(p.solver.stop.max_iterations, 7);
  // The parameters first, then the internal settings (solver/max_iterations).
  EXPECT_EQ(hand_ik::tools::describeTrackerParameters(p),
            "constraints/self_collision=false, continuity/max_joint_speed=2, "
            "solver/max_iterations=7");
  EXPECT_EQ(hand_ik::tools::describeTrackerParameters(TrackerParams{}), "defaults");
}

// An experiment sets internal settings by their paths, as the parameters.
TEST(TrackerSettings, SetsInternalSettings) {
  TrackerParams p;
  hand_ik::tools::setTrackerParameters(
      p,
      "constraints/branch_hold_time=0, input/reacquire_max_speed=0.5,"
      "constraints/straight_distal_hyperextension=false, solver/tolerance=2e-5,"
      "~constraints/claw_prior=true, continuity/prediction_coupling=0.5");
  EXPECT_EQ(p.constraints.branch_hold_time, 0.0);
  EXPECT_TRUE(p.constraints.claw_prior);
  EXPECT_EQ(p.continuity.prediction_coupling, 0.5);
  EXPECT_EQ(p.input.reacquire_max_speed, 0.5);
  EXPECT_FALSE(p.constraints.straight_distal_hyperextension);
  EXPECT_EQ(p.solver.stop.tolerance, 2e-5);
  EXPECT_EQ(hand_ik::tools::describeTrackerParameters(p),
            "solver/tolerance=2e-05, constraints/claw_prior=true, constraints/branch_hold_time=0, "
            "constraints/straight_distal_hyperextension=false, continuity/prediction_coupling=0.5, "
            "input/reacquire_max_speed=0.5");
  EXPECT_NE(thrown([&] {
              hand_ik::tools::setTrackerParameters(p, "constraints/branch_hold_time=soon");
            }).find("constraints/branch_hold_time=soon: must be a number"),
            std::string::npos);
}

TEST(TrackerSettings, RefusesUnknownPathsAndBadValuesNamingThem) {
  TrackerParams p;
  EXPECT_NE(thrown([&] {
              hand_ik::tools::setTrackerParameters(p, "continuity/max_speed=2");
            }).find("no tracker parameter 'continuity/max_speed'"),
            std::string::npos);
  EXPECT_NE(thrown([&] {
              hand_ik::tools::setTrackerParameters(p, "solver/max_iterations=2.5");
            }).find("solver/max_iterations=2.5: must be an integer"),
            std::string::npos);
  EXPECT_NE(thrown([&] {
              hand_ik::tools::setTrackerParameters(p, "constraints/claw_prior=yes");
            }).find("constraints/claw_prior=yes: must be a bool"),
            std::string::npos);
  EXPECT_NE(thrown([&] {
              hand_ik::tools::setTrackerParameters(p, "solver/tolerance");
            }).find("expected group/name=value"),
            std::string::npos);
  EXPECT_EQ(p.solver.stop.max_iterations, TrackerParams{}.solver.stop.max_iterations);
}

TEST(TrackerSettings, ReadsAFileLaidOutAsTheNodesConfig) {
  // The shipped config: every tracker parameter as TrackerParams' default (the YAML's
  // 0.6667 for 2/3 aside), the internal settings too (the file does not set them).
  TrackerParams shipped;
  hand_ik::tools::loadTrackerParameters(shipped, "config/hand_ik.yaml");
  const TrackerParams defaults{};
  int entries = 0;
  const auto compare = [&](const hand_ik::hand::ParameterInfo& info, const auto& field) {
    const auto same = [&](const hand_ik::hand::ParameterInfo& d, const auto& def) {
      if (std::string(d.path) != info.path) return;
      ++entries;
      EXPECT_NEAR(static_cast<double>(field), static_cast<double>(def),
                  1e-4 * std::abs(static_cast<double>(def)))
          << info.path;
    };
    hand_ik::hand::forEachSetting(defaults, same);
  };
  hand_ik::hand::forEachSetting(shipped, compare);
  EXPECT_EQ(entries, 25 + 20);

  const fs::path file = fs::path(::testing::TempDir()) / "hand_ik_tracker_settings.yaml";
  std::ofstream(file) << "urdf_path: ignored.urdf\ncontinuity:\n  max_joint_speed: 2.5\n"
                         "constraints:\n  self_collision: false\n  branch_hold_time: 0.05\n"
                         "solver:\n  max_iterations: 12\n";
  TrackerParams p;
  hand_ik::tools::loadTrackerParameters(p, file.string());
  EXPECT_EQ(p.continuity.max_joint_speed, 2.5);
  EXPECT_FALSE(p.constraints.self_collision);
  EXPECT_EQ(p.constraints.branch_hold_time, 0.05);
  EXPECT_EQ(p.solver.stop.max_iterations, 12);
  EXPECT_EQ(hand_ik::tools::describeTrackerParameters(p),
            "constraints/self_collision=false, continuity/max_joint_speed=2.5, "
            "solver/max_iterations=12, constraints/branch_hold_time=0.05");
  std::ofstream(file) << "continuity:\n  max_joint_speed: fast\n";
  EXPECT_NE(thrown([&] {
              hand_ik::tools::loadTrackerParameters(p, file.string());
            }).find("continuity/max_joint_speed must be a number, got 'fast'"),
            std::string::npos);
  fs::remove(file);
  EXPECT_NE(thrown([&] {
              hand_ik::tools::loadTrackerParameters(p, "/nonexistent.yaml");
            }).find("/nonexistent.yaml"),
            std::string::npos);
}

std::string run(const std::string& command, int& status) {
  std::string out;
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen((command + " 2>&1").c_str(), "r"), pclose);
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), static_cast<int>(buf.size()), pipe.get()) != nullptr) out += buf.data();
  status = pclose(pipe.release());
  return out;
}

/// Runs `command`, a bad command line: exit 2, its output saying `message`.
void expectRefused(const std::string& command, const std::string& message) {
  int status = 0;
  const std::string out = run(command, status);
  EXPECT_EQ(WEXITSTATUS(status), 2) << command << ": " << out;
  EXPECT_NE(out.find(message), std::string::npos) << command << ": " << out;
}

// The benchmark with settings: the flicks under the old 2 m/s joint-speed cap trail their
// markers again (the figure Accuracy.FlicksAreFollowed guards against), and the table says
// which parameters and internal settings it ran with (a time budget of -1 s is off, as the
// default 0); a value the tracker refuses is named by its ROS path, or by its C++ member.
TEST(TrackerSettings, BenchmarkRunsWithThemAndSaysWhich) {
  const std::string exe = HAND_IK_BENCH_ACCURACY_EXE;
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_tracker_settings_bench";
  int status = 0;
  const std::string out =
      run(exe + " --recording '' --only seed_flick --work-dir '" + work.string() +
              "' --set continuity/max_joint_speed=2,solver/time_budget=-1",
          status);
  EXPECT_EQ(status, 0) << out;
  EXPECT_NE(out.find("tracker parameters: continuity/max_joint_speed=2, solver/time_budget=-1\n"),
            std::string::npos)
      << out;
  const auto row = out.find("\nseed_flick ");
  ASSERT_NE(row, std::string::npos) << out;
  double rmse = 0.0;
  ASSERT_EQ(std::sscanf(out.c_str() + row, "\nseed_flick %*d %lf", &rmse), 1) << out;
  EXPECT_GT(rmse, 3.5) << out;  // 4.99 mm: the lag the 5 m/s default removed
  const std::string bad = run(exe + " --recording '' --only seed_flick --work-dir '" +
                                  work.string() + "' --set continuity/max_joint_speed=-1",
                              status);
  EXPECT_NE(status, 0);
  EXPECT_NE(bad.find("~continuity/max_joint_speed must be finite and >= 0"), std::string::npos)
      << bad;
  const std::string bad_internal = run(exe + " --recording '' --only seed_flick --work-dir '" +
                                           work.string() + "' --set solver/max_iterations=0",
                                       status);
  EXPECT_NE(status, 0);
  EXPECT_NE(bad_internal.find("TrackerParams::solver.stop.max_iterations must be >= 1, got 0"),
            std::string::npos)
      << bad_internal;
  fs::remove_all(work);
}

// --set and --only given more than once add up, in order (a second --set used to replace
// the first without a word); any other option given twice is a bad command line, named.
TEST(TrackerSettings, BenchmarkListsAddUpOtherOptionsAreGivenOnce) {
  const std::string exe = HAND_IK_BENCH_ACCURACY_EXE;
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_tracker_settings_lists";
  const std::string base = exe + " --recording '' --work-dir '" + work.string() + "'";
  int status = 0;
  const std::string out = run(base +
                                  " --only seed_flick --only seed_contact --set "
                                  "continuity/max_joint_speed=2 --set constraints/claw_prior=true",
                              status);
  EXPECT_EQ(status, 0) << out;
  EXPECT_NE(
      out.find("tracker parameters: continuity/max_joint_speed=2, constraints/claw_prior=true\n"),
      std::string::npos)
      << out;
  EXPECT_NE(out.find("\nseed_flick "), std::string::npos) << out;
  EXPECT_NE(out.find("\nseed_contact "), std::string::npos) << out;
  EXPECT_EQ(out.find("\nseed_grasp "), std::string::npos) << out;
  expectRefused(base + " --only seed_flick --sim-noise 0.001 --sim-noise 0.002",
                "option '--sim-noise' given twice");
  const std::string help = run(exe + " --help", status);
  const std::size_t set = help.find("--set LIST");
  ASSERT_NE(set, std::string::npos) << help;
  const std::size_t next = help.find("\n  --", set + 1);
  EXPECT_NE(help.substr(set, next - set).find("(may be given more than once)"), std::string::npos)
      << help;
  fs::remove_all(work);
}

// The benchmark under other simulated conditions (--sim-noise, --declared-noise,
// --grasp-ratio): the table says which, the goals are printed without a verdict, and a
// noise of 0 with nothing declared, a range that is not MIN,MAX or one the simulator cannot
// draw from is a bad command line.
TEST(TrackerSettings, BenchmarkSaysUnderWhichSimulatedConditions) {
  const std::string exe = HAND_IK_BENCH_ACCURACY_EXE;
  const fs::path work = fs::path(::testing::TempDir()) / "hand_ik_tracker_settings_conditions";
  const std::string base =
      exe + " --recording '' --only seed_flick --work-dir '" + work.string() + "'";
  int status = 0;
  const std::string issue = run(base, status);
  EXPECT_EQ(status, 0) << issue;
  EXPECT_NE(issue.find("simulated scenarios: marker noise 0.500 mm per axis, declared 0.500 mm; "
                       "DIP/PIP the simulator's, thumb IP/MCP the simulator's\n"),
            std::string::npos)
      << issue;
  EXPECT_EQ(issue.find("not the issue's conditions"), std::string::npos) << issue;
  const fs::path json = fs::path(::testing::TempDir()) / "hand_ik_tracker_settings_conditions.json";
  const std::string other =
      run(base + " --sim-noise 0 --declared-noise 0.0001 --grasp-ratio 0.5,0.8 --json '" +
              json.string() + "'",
          status);
  EXPECT_EQ(status, 0) << other;
  EXPECT_NE(other.find("simulated scenarios: marker noise 0.000 mm per axis, declared 0.100 mm; "
                       "DIP/PIP 0.500..0.800, thumb IP/MCP the simulator's\n"),
            std::string::npos)
      << other;
  EXPECT_NE(other.find("joint-centre RMSE (mm)"), std::string::npos) << other;
  EXPECT_NE(other.find("not the issue's conditions\n"), std::string::npos) << other;
  EXPECT_EQ(other.find(" met\n"), std::string::npos) << other;
  {
    std::ifstream in(json);
    const std::string j((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(j.find("\"noise_mm\": 0, \"declared_noise_mm\": 0.1, \"grasp_ratio\": [0.5, 0.8], "
                     "\"grasp_thumb_ratio\": null, \"issue_conditions\": false"),
              std::string::npos)
        << j;
  }
  expectRefused(base + " --sim-noise 0", "--sim-noise 0 needs --declared-noise > 0");
  expectRefused(base + " --grasp-thumb-ratio 1,0.2",
                "--grasp-thumb-ratio '1,0.2': grasp coupling ratio ranges must be finite with 0 "
                "<= min <= max");
  expectRefused(base + " --grasp-ratio 0.5", "option '--grasp-ratio' must be MIN,MAX, got '0.5'");
  fs::remove(json);
  fs::remove_all(work);
}

}  // namespace
