// hand_ik_eval: scores a bag with hand_ik's output against its ground truth (or, without
// one, reports consistency figures). See docs/tools.md.
#include <fstream>
#include <iostream>

#include "common/cli.hpp"
#include "common/eval.hpp"
#include "common/urdf_tree.hpp"

int main(int argc, char** argv) {
  using namespace hand_ik;
  tools::ArgParser args(
      "hand_ik_eval", "BAG [options]",
      "Scores a bag holding hand_ik's output (/joint_states, /tf + /tf_static, /hand_ik/status)\n"
      "and, where present, the ground truth (/ground_truth/joint_states, /ground_truth/tf) and\n"
      "the input markers (/markers). Prints a table per finger, palm and overall: joint-centre\n"
      "error RMSE/max (mm), joint-angle RMSE (deg), fingertip residual to its marker (mm), jerk\n"
      "relative to the ground truth, jumps, NaN count; then dropped / out-of-order frames and\n"
      "latency (bag receipt time - header stamp). Without ground truth: bone-length constancy\n"
      "and the spread of each unused marker's distance to its bone. Exit status: 0 scored,\n"
      "1 error, 2 bad command line.");
  args.addPositional("BAG", "the bag to score");
  args.addOption("urdf", "FILE", "the hand URDF (joint centres of each finger)",
                 tools::defaultConfigPath("config/urdf/hand_right.urdf"));
  args.addOption("markers", "FILE", "marker map YAML (labels -> marker links)",
                 tools::defaultConfigPath("config/markers_glove.yaml"));
  args.addOption("world-frame", "FRAME", "frame of the ground truth and the markers", "mocap");
  args.addOption("jump-threshold", "METRES",
                 "a joint centre moving more than this between output frames is a jump", "0.01");
  args.addOption("spurious-reference-step", "METRES",
                 "a jump is spurious when the truth (or the finger's markers relative to the "
                 "palm) moved less than this",
                 "0.005");
  args.addOption("gap-min-frames", "FRAMES",
                 "a tip marker hidden this many frames is a gap (error scored at its end)", "10");
  args.addOption("stamp-tolerance", "SECONDS", "stamps closer than this are the same frame",
                 "0.0001");
  args.addOption("trace-finger", "NAME", "finger whose tip is traced in the plots", "index");
  args.addOption("json", "FILE", "write the scores as JSON (docs/tools.md has the schema)");
  args.addOption("csv", "FILE", "write the table as CSV");
  args.addOption("frames-csv", "FILE", "write per-frame errors and the tip trace as CSV");
  args.addOption("plots", "DIR",
                 "write error_over_time.png and tip_trace.png (gnuplot) and their data to DIR");
  args.addOption("joint-states-topic", "TOPIC", "output joint states", "/joint_states");
  args.addOption("tf-topic", "TOPIC", "output tf (e.g. /ground_truth/tf to score the truth)",
                 "/tf");
  args.addOption("status-topic", "TOPIC", "output status", "/hand_ik/status");
  args.addOption("markers-topic", "TOPIC", "input markers", "/markers");
  args.addOption("marker-units", "m|mm", "unit of the /markers positions", "m");
  args.addFlag("quiet", "do not print the table");
  args.setEpilog(
      "Example:\n  rosrun hand_ik hand_ik_eval run.bag --json run.json --plots run_plots/");
  try {
    if (!args.parse(argc, argv, std::cout)) return 0;
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_eval: " << e.what() << "\n";
    return 2;
  }
  try {
    tools::EvalOptions opt;
    opt.world_frame = args.value("world-frame");
    opt.jump_threshold = args.number("jump-threshold");
    opt.spurious_reference_step = args.number("spurious-reference-step");
    opt.gap_min_frames = static_cast<int>(args.integer("gap-min-frames"));
    if (!(opt.spurious_reference_step > 0.0)) {
      throw tools::UsageError("--spurious-reference-step must be > 0");
    }
    if (opt.gap_min_frames < 1) throw tools::UsageError("--gap-min-frames must be >= 1");
    opt.stamp_tolerance = args.number("stamp-tolerance");
    opt.joint_states_topic = args.value("joint-states-topic");
    opt.status_topic = args.value("status-topic");
    opt.tf_topic = args.value("tf-topic");
    const std::string marker_units = args.value("marker-units");
    if (marker_units != "m" && marker_units != "mm") {
      throw tools::UsageError("--marker-units must be m or mm, got '" + marker_units + "'");
    }
    opt.marker_scale = marker_units == "mm" ? 0.001 : 1.0;
    opt.markers_topic = args.value("markers-topic");
    if (!(opt.jump_threshold > 0.0)) throw tools::UsageError("--jump-threshold must be > 0");
    if (!(opt.stamp_tolerance >= 0.0)) throw tools::UsageError("--stamp-tolerance must be >= 0");
    const std::string trace = args.value("trace-finger");
    opt.trace_finger = -1;
    for (int f = 0; f < tools::kToolFingers; ++f) {
      if (trace == tools::kFingerNames[f]) opt.trace_finger = f;
    }
    if (opt.trace_finger < 0) {
      throw tools::UsageError("--trace-finger must be thumb, index, middle, ring or little");
    }
    const tools::EvalHand hand = tools::loadEvalHand(args.value("urdf"), args.value("markers"));
    const tools::EvalReport report = tools::evaluateBag(args.value("BAG"), hand, opt);
    if (!args.flag("quiet")) tools::printTable(std::cout, report);
    auto open = [](const std::string& path) {
      std::ofstream f(path);
      if (!f) throw tools::ToolConfigError("cannot write '" + path + "'");
      return f;
    };
    if (args.has("json")) {
      auto f = open(args.value("json"));
      tools::writeJson(f, report);
    }
    if (args.has("csv")) {
      auto f = open(args.value("csv"));
      tools::writeSummaryCsv(f, report);
    }
    if (args.has("frames-csv")) {
      auto f = open(args.value("frames-csv"));
      tools::writeFramesCsv(f, report);
    }
    if (args.has("plots")) {
      const std::string err = tools::writePlots(args.value("plots"), report);
      if (!err.empty()) {
        std::cerr << "hand_ik_eval: plots: " << err << "\n";
        return 1;
      }
    }
    return 0;
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_eval: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "hand_ik_eval: error: " << e.what() << "\n";
    return 1;
  }
}
