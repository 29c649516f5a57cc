// hand_ik_bench_accuracy: the accuracy goal table of docs/benchmarks.md in one run.
// Simulates each scenario at 100 Hz with 0.5 mm noise (--sim-noise, --grasp-ratio), tracks it with
// the ROS-free Tracker (TrackerParams defaults = config/hand_ik.yaml as shipped; --params, --set),
// scores it with hand_ik_eval's metrics, and the same on the real glove recording.
#include <unistd.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "common/accuracy.hpp"
#include "common/cli.hpp"
#include "common/sim.hpp"
#include "common/tracker_settings.hpp"

int main(int argc, char** argv) {
  using namespace hand_ik;
  tools::ArgParser args(
      "hand_ik_bench_accuracy", "[options]",
      "Prints the accuracy goal table (docs/benchmarks.md): per scenario joint-centre RMSE\n"
      "and max, jumps over 10 mm, spurious jumps, tip residual <= 1 mm, *_middle marker\n"
      "figures, constraint violations where the truth has none, fingertip error at the end\n"
      "of occlusion gaps; then the issue's goals, met or missed. Progress on stderr. Exit\n"
      "status: 0 printed (goals met or not), 1 error, 2 bad command line.");
  args.addListOption("only", "LIST", "comma-separated scenario names (default: all)");
  args.addOption("recording", "FILE",
                 "the real glove recording (TSV); empty: skip it [default: "
                 "$HAND_IK_REAL_RECORDING, else ../shared/data/qualisys_right_hand_glove.tsv "
                 "beside the source tree, else /work/shared/data/...]",
                 tools::defaultRealRecordingPath());
  args.addOption("json", "FILE", "also write the figures as JSON");
  args.addOption("work-dir", "DIR", "where the bags are written (removed unless --keep)",
                 (std::filesystem::temp_directory_path() /
                  ("hand_ik_bench_accuracy_" + std::to_string(getpid())))
                     .string());
  args.addFlag("keep", "keep the simulated and scored bags in --work-dir");
  args.addOption("params", "FILE",
                 "the tracker's parameters from a YAML file laid out as config/hand_ik.yaml "
                 "(the node's ~solver/..., ~constraints/..., ~continuity/..., ~input/..., "
                 "and the internal settings of docs/method.md under the same groups; "
                 "other keys ignored) [default: TrackerParams' defaults = the shipped "
                 "config/hand_ik.yaml]");
  args.addListOption("set", "LIST",
                     "comma-separated tracker parameters by their ROS path, or internal settings "
                     "by theirs, after --params: e.g. continuity/max_joint_speed=2,"
                     "constraints/claw_prior=true,constraints/branch_hold_time=0 (the "
                     "simulated scenarios use --declared-noise for solver/marker_noise and "
                     "solver/bone_marker_noise)");
  args.addOption("sim-noise", "METRES",
                 "the simulated scenarios' marker noise per axis (the issue's goals are at "
                 "0.5 mm)",
                 "0.0005");
  args.addOption("declared-noise", "METRES",
                 "the noise the simulated scenarios tell the tracker (solver/marker_noise and "
                 "solver/bone_marker_noise; > 0) [default: --sim-noise]");
  args.addOption("grasp-ratio", "MIN,MAX",
                 "the simulated grasps' DIP/PIP range per finger and keyframe, as hand_ik_sim's "
                 "[default: the simulator's 0.3,1.0]");
  args.addOption("grasp-thumb-ratio", "MIN,MAX",
                 "the same for the thumb's IP/MCP [default: the simulator's 0.2,1.0]");
  args.addFlag("list", "list the scenarios and exit");
  try {
    if (!args.parse(argc, argv, std::cout)) return 0;
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_bench_accuracy: " << e.what() << "\n";
    return 2;
  }
  try {
    std::string recording = args.value("recording");
    if (!recording.empty() && !std::filesystem::exists(recording)) {
      std::cerr << "hand_ik_bench_accuracy: no recording at '" << recording
                << "': real_glove skipped\n";
      recording.clear();
    }
    std::vector<tools::AccuracyScenario> scenarios = tools::standardScenarios(recording);
    if (args.flag("list")) {
      for (const auto& s : scenarios) std::cout << s.name << "  " << s.what << "\n";
      return 0;
    }
    if (args.has("only")) {
      std::set<std::string> wanted;
      std::stringstream list(args.value("only"));
      for (std::string item; std::getline(list, item, ',');) wanted.insert(item);
      std::vector<tools::AccuracyScenario> kept;
      for (const auto& s : scenarios) {
        if (wanted.erase(s.name) != 0) kept.push_back(s);
      }
      if (!wanted.empty()) {
        throw tools::UsageError("unknown scenario '" + *wanted.begin() + "' (see --list)");
      }
      scenarios = kept;
    }
    // The simulator's settings, for every simulated scenario, each checked by the rules of
    // what takes it (the simulator's tools::validate, the tracker's TrackerParams::validate)
    // and refused naming its option.
    auto simulatorTakes = [&](const std::string& name, const tools::SimOptions& o) {
      try {
        tools::validate(o);
      } catch (const tools::ToolConfigError& e) {
        throw tools::UsageError("--" + name + " '" + args.value(name) + "': " + e.what());
      }
    };
    const double sim_noise = args.number("sim-noise");
    {
      tools::SimOptions o;
      o.noise_sigma = sim_noise;
      simulatorTakes("sim-noise", o);
    }
    std::optional<double> declared;
    if (args.has("declared-noise")) declared = args.number("declared-noise");
    {
      hand::TrackerParams told;
      told.solver.marker_noise = told.solver.bone_marker_noise = declared.value_or(sim_noise);
      try {
        told.validate();
      } catch (const std::invalid_argument& e) {
        throw tools::UsageError(
            declared ? "--declared-noise '" + args.value("declared-noise") + "': " + e.what()
                     : std::string("--sim-noise 0 needs --declared-noise > 0: ") + e.what());
      }
    }
    // A ratio range the simulator takes (0 <= MIN <= MAX), else unset: the simulator's.
    auto ratioRange = [&](const std::string& name) -> std::optional<std::pair<double, double>> {
      if (!args.has(name)) return std::nullopt;
      const std::pair<double, double> r = args.range(name);
      tools::SimOptions o;
      std::tie(o.grasp_ratio_min, o.grasp_ratio_max) = r;
      simulatorTakes(name, o);
      return r;
    };
    const auto grasp_ratio = ratioRange("grasp-ratio");
    const auto grasp_thumb_ratio = ratioRange("grasp-thumb-ratio");
    for (auto& s : scenarios) {
      s.noise_sigma = sim_noise;
      s.declared_noise = declared;
      s.grasp_ratio = grasp_ratio;
      s.grasp_thumb_ratio = grasp_thumb_ratio;
    }
    hand::TrackerParams params;
    if (args.has("params")) tools::loadTrackerParameters(params, args.value("params"));
    if (args.has("set")) tools::setTrackerParameters(params, args.value("set"));
    params.validate();
    const std::string work = args.value("work-dir");
    std::vector<tools::AccuracyResult> results;
    for (const auto& s : scenarios) {
      std::cerr << "hand_ik_bench_accuracy: " << s.name << " ..." << std::flush;
      results.push_back(tools::runScenario(s, params, work, args.flag("keep")));
      std::cerr << " " << results.back().frames << " frames, " << results.back().total_seconds
                << " s\n";
    }
    if (!args.flag("keep")) {
      std::error_code ec;
      std::filesystem::remove(work, ec);  // only if empty
    }
    std::cout << "tracker parameters: " << tools::describeTrackerParameters(params) << "\n";
    for (const auto& s : scenarios) {
      if (!s.simulated()) continue;
      std::cout << "simulated scenarios: " << tools::describeSimulation(s) << "\n";
      break;
    }
    tools::printAccuracyTable(std::cout, results);
    if (args.has("json")) {
      std::ofstream j(args.value("json"));
      if (!j) throw std::runtime_error("cannot write '" + args.value("json") + "'");
      tools::writeAccuracyJson(j, results);
    }
    return 0;
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_bench_accuracy: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "hand_ik_bench_accuracy: error: " << e.what() << "\n";
    return 1;
  }
}
