// hand_ik_sim: simulated mocap recordings of a URDF hand with ground truth. See docs/tools.md.
#include <filesystem>
#include <iostream>
#include <tuple>
#include <vector>

#include "common/cli.hpp"
#include "common/progress.hpp"
#include "common/sim.hpp"
#include "common/urdf_tree.hpp"

int main(int argc, char** argv) {
  using namespace hand_ik;
  tools::ArgParser args(
      "hand_ik_sim", "-o OUTPUT.bag [options]",
      "Drives the URDF hand through motions along minimum-jerk trajectories within its joint\n"
      "limits and writes a bag: the markers of the marker map on /markers\n"
      "(hand_ik_msgs/MarkerArray), the ground truth on /ground_truth/joint_states (every URDF\n"
      "joint) and /ground_truth/tf (every link's pose directly in the mocap frame). The same\n"
      "options and seed give a bit-identical bag. Exit status: 0 written, 1 error, 2 bad\n"
      "command line.");
  args.addOption("output", "FILE", "the bag to write", "", true);
  args.addShort('o', "output");
  args.addListOption(
      "motion", "LIST",
      "comma-separated motions, played in order and repeated: fist, pinch, spread, "
      "piano, flick, wrist, random (a long random mix), grasp (everyday grasps, "
      "coupling ratios drawn per keyframe), tripod, key_pinch (both drawn too), "
      "occluded_fist (a tip hidden during each closure), calibration (the "
      "calibration protocol of README: open/close, spread, thumb to each fingertip, "
      "grasps), swing (the grasps while the wrist swings, 0.3..0.45 s per keyframe), all "
      "(fist .. wrist)",
      "all");
  args.addOption("duration", "SECONDS",
                 "length of the recording [default: 10; one pass of the protocol, about 25 s, "
                 "for --motion calibration alone]");
  args.addOption("rate", "HZ", "capture rate, 60..1000", "120");
  args.addOption("noise", "MM", "marker noise sigma per axis, millimetres", "0");
  args.addOption("occlusion-probability", "P",
                 "per marker and frame: chance that an occlusion burst starts", "0");
  args.addOption("occlusion-burst", "FRAMES", "mean occlusion burst length (1..2*mean-1)", "10");
  args.addOption("swap-probability", "P", "per frame: chance that two markers swap labels", "0");
  args.addOption("swap-length", "FRAMES", "frames a label swap lasts", "5");
  args.addOption("units", "m|mm", "unit of the marker positions (ground truth stays in m)", "m");
  args.addOption("side", "right|left", "hand side (selects the default URDF)", "right");
  args.addOption("scale", "FACTOR", "scales every length of the hand", "1");
  args.addOption("hand-length", "METRES",
                 "scale the hand to this length (hand_root to the middle fingertip, joints at "
                 "0); replaces --scale");
  args.addOption("marker-offset-noise", "METRES",
                 "moves each marker on its bone by a fixed vector, uniform in +-this per axis "
                 "of the bone frame, for the whole recording",
                 "0");
  args.addOption("flick-time", "MIN,MAX", "a flick's extension time is drawn in [MIN, MAX] s",
                 "0.06,0.08");
  args.addOption("grasp-ratio", "MIN,MAX",
                 "grasp, tripod, key_pinch: DIP/PIP drawn in [MIN, MAX] per finger and keyframe",
                 "0.3,1.0");
  args.addOption("grasp-thumb-ratio", "MIN,MAX", "the same for thumb IP/MCP", "0.2,1.0");
  args.addOption("gap-frames", "FRAMES", "occluded_fist: frames a tip marker is hidden", "40");
  args.addOption("urdf", "FILE", "hand URDF [default: config/urdf/hand_<side>.urdf]");
  args.addOption("markers", "FILE", "marker map YAML: the markers to emit",
                 tools::defaultConfigPath("config/markers_glove.yaml"));
  args.addOption("coupling", "RATIO|none",
                 "DIP = RATIO x PIP on index..little along every motion (natural finger "
                 "motion); none: DIP moves independently",
                 "2/3");
  args.addOption("thumb-coupling", "RATIO|none",
                 "thumb IP = RATIO x thumb MCP along every motion; none: independent", "0.5");
  args.addOption("seed", "N", "random seed", "1");
  args.addOption("frame-id", "ID", "mocap frame of markers and ground truth", "mocap");
  args.addOption("start-time", "SECONDS", "stamp of the first frame", "1.0");
  args.addFlag("overwrite", "replace OUTPUT if it exists");
  args.addFlag("quiet", "no progress bar or summary");
  args.setEpilog(
      "Example:\n  rosrun hand_ik hand_ik_sim -o pinch.bag --motion pinch --noise 0.5 "
      "--occlusion-probability 0.002 --seed 7");
  try {
    if (!args.parse(argc, argv, std::cout)) return 0;
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_sim: " << e.what() << "\n";
    return 2;
  }
  try {
    tools::SimOptions opt;
    const std::string side = args.value("side");
    if (side != "right" && side != "left") {
      throw tools::UsageError("--side must be right or left, got '" + side + "'");
    }
    opt.urdf = args.has("urdf") ? args.value("urdf")
                                : tools::defaultConfigPath("config/urdf/hand_" + side + ".urdf");
    opt.marker_map = args.value("markers");
    try {  // an unknown motion is a bad command line (exit 2)
      opt.motions = tools::parseMotions(args.value("motion"));
    } catch (const tools::ToolConfigError& e) {
      throw tools::UsageError(e.what());
    }
    opt.duration = 10.0;  // set below, once the URDF and the scale are known
    opt.rate = args.number("rate");
    opt.noise_sigma = args.number("noise") * 1e-3;
    opt.occlusion_probability = args.number("occlusion-probability");
    opt.occlusion_burst = static_cast<int>(args.integer("occlusion-burst"));
    opt.swap_probability = args.number("swap-probability");
    opt.swap_length = static_cast<int>(args.integer("swap-length"));
    const std::string units = args.value("units");
    if (units != "m" && units != "mm") {
      throw tools::UsageError("--units must be m or mm, got '" + units + "'");
    }
    opt.millimetres = units == "mm";
    opt.scale = args.number("scale");
    if (args.has("hand-length")) opt.hand_length = args.number("hand-length");
    opt.marker_offset_noise = args.number("marker-offset-noise");
    auto range = [&](const std::string& name, double& lo, double& hi) {
      std::tie(lo, hi) = args.range(name);
    };
    range("flick-time", opt.flick_time_min, opt.flick_time_max);
    range("grasp-ratio", opt.grasp_ratio_min, opt.grasp_ratio_max);
    range("grasp-thumb-ratio", opt.grasp_thumb_ratio_min, opt.grasp_thumb_ratio_max);
    opt.gap_frames = static_cast<int>(args.integer("gap-frames"));
    try {  // a bad ratio is a bad command line (exit 2)
      opt.dip_pip_ratio = tools::parseCouplingRatio(args.value("coupling"), "--coupling");
      opt.thumb_ip_mcp_ratio =
          tools::parseCouplingRatio(args.value("thumb-coupling"), "--thumb-coupling");
    } catch (const tools::ToolConfigError& e) {
      throw tools::UsageError(e.what());
    }
    const long seed = args.integer("seed");
    if (seed < 0) throw tools::UsageError("--seed must be >= 0");
    opt.seed = static_cast<std::uint64_t>(seed);
    opt.frame_id = args.value("frame-id");
    opt.start_time = args.number("start-time");
    if (args.has("duration")) {
      opt.duration = args.number("duration");
    } else if (opt.motions == std::vector<tools::Motion>{tools::Motion::kCalibration}) {
      tools::validate(opt);  // the options the pass is built with
      opt.duration = tools::calibrationPassDuration(opt);
    }
    tools::validate(opt);
    const std::string output = args.value("output");
    if (std::filesystem::exists(output) && !args.flag("overwrite")) {
      std::cerr << "hand_ik_sim: '" << output << "' exists (use --overwrite)\n";
      return 1;
    }
    const bool quiet = args.flag("quiet");
    const auto frames = static_cast<std::size_t>(opt.duration * opt.rate) + 1;
    tools::Progress progress(std::cerr, "frames", frames, !quiet);
    const tools::SimSummary s = tools::simulateToBag(opt, output, &progress);
    if (!quiet) {
      std::cerr << "hand_ik_sim: wrote " << s.frames << " frames of " << s.markers << " markers ("
                << s.occluded_samples << " occluded, " << s.swapped_samples
                << " relabelled samples, " << s.gaps.size() << " scripted gaps, scale " << s.scale
                << ") to " << output << "\n";
    }
    return 0;
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_sim: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "hand_ik_sim: error: " << e.what() << "\n";
    return 1;
  }
}
