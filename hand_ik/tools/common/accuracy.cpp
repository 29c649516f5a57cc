#include "common/accuracy.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/JointState.h>
#include <tf2_msgs/TFMessage.h>

#include "common/bag_util.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "hand_ik/io/mocap_file.hpp"

namespace hand_ik::tools {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
constexpr double kMm = 1000.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRate = 100.0;  // Hz
constexpr double kStart = 1.0;   // s, stamp of the first frame

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ToolConfigError("cannot read '" + path + "'");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

/// The real recording as an input bag (/markers only).
void recordingToBag(const std::string& tsv, const std::string& path) {
  const io::Recording rec = io::readMocapFile(tsv);
  if (rec.frames.empty()) throw ToolConfigError("'" + tsv + "' has no frames");
  AtomicBag bag(path);
  const double t0 = rec.frames.front().time;
  for (std::size_t i = 0; i < rec.frames.size(); ++i) {
    const ros::Time stamp = rosTimeFromSeconds(kStart + rec.frames[i].time - t0, "stamp");
    hand_ik_msgs::MarkerArray ma = toMarkerArray(rec, i, "mocap", stamp);
    ma.frame_number = i + 1;
    bag.write("/markers", stamp, ma);
  }
  bag.commit();
}

/// Tracks every /markers frame of `input` and writes `scored`: the input's messages, the
/// output on /joint_states and every link's pose in the markers' frame on /tf (what
/// robot_state_publisher makes of the node's output).
std::size_t track(const std::string& input, const std::string& scored, const hand::HandModel& model,
                  const UrdfTree& tree, const hand::TrackerParams& params, double& track_seconds) {
  hand::Tracker tracker(model, params);
  std::map<std::string, int> marker_of_label;
  for (int m = 0; m < model.markerCount(); ++m) marker_of_label[model.markerLabel(m)] = m;
  std::vector<int> model_joint(static_cast<std::size_t>(tree.jointCount()), -1);
  for (int j = 0; j < tree.jointCount(); ++j) {
    for (int k = 0; k < model.jointCount(); ++k) {
      if (model.jointName(k) == tree.jointNames()[static_cast<std::size_t>(j)]) {
        model_joint[static_cast<std::size_t>(j)] = k;
      }
    }
  }
  std::vector<std::string> names;
  for (int k = 0; k < model.jointCount(); ++k) names.push_back(model.jointName(k));

  rosbag::Bag in(input, rosbag::bagmode::Read);
  AtomicBag out(scored);
  std::vector<double> q(static_cast<std::size_t>(tree.jointCount()), 0.0);
  std::vector<Eigen::Isometry3d> poses;
  std::size_t frames = 0;
  track_seconds = 0.0;
  hand::MarkerFrame frame;
  for (const rosbag::MessageInstance& mi : rosbag::View(in)) {
    out.bag().write(mi.getTopic(), mi.getTime(), mi);
    if (mi.getTopic() != "/markers") continue;
    const auto ma = mi.instantiate<hand_ik_msgs::MarkerArray>();
    if (!ma) continue;
    frame.stamp = ma->header.stamp.toSec();
    frame.visible.fill(false);
    for (const hand_ik_msgs::Marker& mk : ma->markers) {
      const auto it = marker_of_label.find(mk.label);
      if (it == marker_of_label.end()) continue;
      const Eigen::Vector3d p(mk.position.x, mk.position.y, mk.position.z);
      frame.position[static_cast<std::size_t>(it->second)] = p;
      frame.visible[static_cast<std::size_t>(it->second)] = !mk.occluded && p.allFinite();
    }
    const auto t0 = Clock::now();
    const hand::HandPose& pose = tracker.update(frame);
    track_seconds += seconds(t0, Clock::now());
    ++frames;

    sensor_msgs::JointState js;
    js.header.stamp = ma->header.stamp;
    js.header.frame_id = ma->header.frame_id;
    js.name = names;
    js.position.assign(pose.angles.begin(), pose.angles.begin() + model.jointCount());
    out.write("/joint_states", ma->header.stamp, js);
    for (std::size_t j = 0; j < q.size(); ++j) {
      q[j] = model_joint[j] >= 0 ? pose.angles[static_cast<std::size_t>(model_joint[j])] : 0.0;
    }
    tree.forwardKinematics(q, pose.root, poses);
    tf2_msgs::TFMessage tf;
    tf.transforms.reserve(poses.size());
    for (std::size_t l = 0; l < poses.size(); ++l) {
      tf.transforms.push_back(
          transformMsg(poses[l], ma->header.frame_id, tree.links()[l].name, ma->header.stamp));
    }
    out.write("/tf", ma->header.stamp, tf);
  }
  out.commit();
  return frames;
}

/// Largest over the finger (non-tip) markers of `get`; NaN without any.
template <typename F>
double overMarkers(const EvalReport& r, F get) {
  double m = kNaN;
  for (const MarkerConsistency& mc : r.markers) {
    const double v = get(mc);
    if (std::isfinite(v)) m = std::isfinite(m) ? std::max(m, v) : v;
  }
  return m;
}

/// The figures of one row of the goal table (mm, fractions, counts).
struct Figures {
  double rmse, max, tip_fraction, middle_residual, middle_std, gap_end;
  std::size_t jumps, spurious, violations, gaps;
};
Figures figures(const AccuracyResult& a) {
  const EvalReport& r = a.report;
  const RowScore& o = r.rows[kOverallRow];
  return {o.joint_centre_error.rms() * kMm,
          o.joint_centre_error.maxOrNaN() * kMm,
          o.tipFractionWithin(1e-3),
          overMarkers(r, [](const MarkerConsistency& m) { return m.residual.rms(); }) * kMm,
          overMarkers(r, [](const MarkerConsistency& m) { return m.distance.stddev(); }) * kMm,
          o.gap_end_error.maxOrNaN() * kMm,
          o.jumps,
          o.spurious_jumps,
          r.has_ground_truth ? r.violations.any.output_only : r.violations.any.output,
          o.gaps};
}

}  // namespace

std::vector<AccuracyScenario> standardScenarios(const std::string& recording_path) {
  std::vector<AccuracyScenario> s;
  auto add = [&](std::string name, std::string what, std::string motions, std::string layout,
                 double duration) -> AccuracyScenario& {
    AccuracyScenario a;
    a.name = std::move(name);
    a.what = std::move(what);
    a.motions = std::move(motions);
    a.layout = std::move(layout);
    a.duration = duration;
    s.push_back(a);
    return s.back();
  };
  add("seed_grasp", "seed layout (8 markers), everyday grasps, tips visible", "grasp", "seed",
      25.0);
  add("glove_grasp", "glove layout (13 markers, *_middle), everyday grasps", "grasp", "glove",
      25.0);
  add("seed_contact", "seed layout, pinch, tripod and key pinch", "pinch,tripod,key_pinch", "seed",
      15.0);
  add("seed_flick", "seed layout, flicks extending in 60-80 ms", "flick", "seed", 10.0);
  add("seed_occluded", "seed layout, fist closing with a tip hidden 40 frames", "occluded_fist",
      "seed", 13.0);
  add("glove_occluded", "glove layout, the same", "occluded_fist", "glove", 13.0);
  add("seed_grasp_small", "seed layout, grasps, hand length 0.16 m", "grasp", "seed", 25.0)
      .hand_length = 0.16;
  add("seed_grasp_large", "seed layout, grasps, hand length 0.22 m", "grasp", "seed", 25.0)
      .hand_length = 0.22;
  add("seed_grasp_occl", "seed layout, grasps, random occlusion bursts (0.2 %/frame, 10)", "grasp",
      "seed", 25.0)
      .occlusion_probability = 0.002;
  add("seed_grasp_offset3", "seed layout, grasps, marker offsets +-3 mm per axis", "grasp", "seed",
      25.0)
      .marker_offset_noise = 0.003;
  add("seed_swing", "seed layout, grasps while the wrist swings (palm up to ~30 m/s^2)", "swing",
      "seed", 15.0);
  add("glove_swing", "glove layout, the same", "swing", "glove", 15.0);
  if (!recording_path.empty()) {
    AccuracyScenario& r =
        add("real_glove", "real Qualisys glove recording, subject URDF", "", "glove", 0.0);
    r.recording = recording_path;
    r.recording_urdf = defaultConfigPath("config/urdf/hand_right_qualisys_subject.urdf");
    r.recording_markers = defaultConfigPath("config/markers_glove.yaml");
  }
  return s;
}

AccuracyResult runScenario(const AccuracyScenario& s, const hand::TrackerParams& params,
                           const std::string& work_dir, bool keep) {
  const auto start = Clock::now();
  AccuracyResult result;
  result.scenario = s;
  const fs::path dir = fs::path(work_dir) / s.name;
  fs::create_directories(dir);
  std::string input = (dir / "input.bag").string();
  const std::string scored = (dir / "scored.bag").string();
  std::string urdf;
  std::string markers;
  // A simulated scenario tells the tracker its sensor model: the simulator's markers sit
  // rigidly on their bones with noise_sigma per axis (or the declared_noise it is told),
  // misplaced by up to marker_offset_noise (uniform: sigma = that / sqrt(3)); a real
  // recording runs with the shipped noise model.
  hand::TrackerParams tracker_params = params;
  if (s.simulated()) {
    const double misplaced = s.marker_offset_noise / std::sqrt(3.0);
    tracker_params.solver.marker_noise = std::hypot(s.declaredNoise(), misplaced);
    tracker_params.solver.bone_marker_noise = std::hypot(s.declaredNoise(), misplaced);
    tracker_params.validate();  // names the parameter where the declared noise is 0
  }
  if (!s.simulated()) {
    urdf = s.recording_urdf;
    markers = s.recording_markers;
    if (s.input_bag.empty()) {
      recordingToBag(s.recording, input);
    } else {
      input = s.input_bag;
    }
  } else {
    markers = defaultConfigPath("config/markers_" + s.layout + ".yaml");
    urdf = defaultConfigPath("config/urdf/hand_right.urdf");
    if (s.hand_length) {
      const double l = *s.hand_length;
      const hand::HandDimensions dims = hand::anthropometricDimensions(
          l, hand::kDefaultHandBreadth * l / hand::kDefaultHandLength);
      urdf = (dir / "subject.urdf").string();
      std::ofstream(urdf) << hand::makeHandUrdf(dims, hand::Side::kRight, "hand_ik_bench_accuracy");
    }
    SimOptions o;
    o.urdf = urdf;
    o.marker_map = markers;
    o.motions = parseMotions(s.motions);
    o.duration = s.duration;
    o.rate = kRate;
    o.noise_sigma = s.noise_sigma;
    if (s.grasp_ratio) std::tie(o.grasp_ratio_min, o.grasp_ratio_max) = *s.grasp_ratio;
    if (s.grasp_thumb_ratio)
      std::tie(o.grasp_thumb_ratio_min, o.grasp_thumb_ratio_max) = *s.grasp_thumb_ratio;
    o.seed = s.seed;
    o.start_time = kStart;
    o.marker_offset_noise = s.marker_offset_noise;
    o.occlusion_probability = s.occlusion_probability;
    o.occlusion_burst = 10;
    (void)simulateToBag(o, input);
  }
  const hand::HandModel model =
      hand::HandModel::fromUrdfString(slurp(urdf), hand::loadMarkerMap(markers));
  const EvalHand eval_hand = loadEvalHand(urdf, markers);
  result.bone_markers_used = false;
  for (int m = 0; m < model.markerCount(); ++m)
    result.bone_markers_used =
        result.bone_markers_used ||
        (params.solver.bone_markers && model.marker(m).role == hand::MarkerRole::kMiddle);
  result.frames = track(input, scored, model, eval_hand.tree, tracker_params, result.track_seconds);
  result.report = evaluateBag(scored, eval_hand, EvalOptions{});
  result.report.frames.clear();  // per-frame records are not needed here
  if (!keep) fs::remove_all(dir);
  result.total_seconds = seconds(start, Clock::now());
  return result;
}

void printAccuracyTable(std::ostream& out, const std::vector<AccuracyResult>& results) {
  out << std::left << std::setw(20) << "scenario" << std::right << std::setw(7) << "frames"
      << std::setw(9) << "jc_rmse" << std::setw(8) << "jc_max" << std::setw(7) << "jumps"
      << std::setw(6) << "spur" << std::setw(10) << "tip<=1mm" << std::setw(9) << "mid_res"
      << std::setw(9) << "mid_std" << std::setw(6) << "viol" << std::setw(11) << "lim/td/col"
      << std::setw(9) << "gap_end" << std::setw(6) << "gaps" << std::setw(9) << "us/frame"
      << "\n";
  for (const AccuracyResult& a : results) {
    const Figures f = figures(a);
    const ConstraintViolations& v = a.report.violations;
    const bool truth = a.report.has_ground_truth;
    std::ostringstream types;
    types << (truth ? v.joint_limits.output_only : v.joint_limits.output) << "/"
          << (truth ? v.transdigital.output_only : v.transdigital.output) << "/"
          << (truth ? v.self_collision.output_only : v.self_collision.output);
    out << std::left << std::setw(20) << a.scenario.name << std::right << std::setw(7) << a.frames
        << std::setw(9) << formatFixed(f.rmse, 2) << std::setw(8) << formatFixed(f.max, 1)
        << std::setw(7) << f.jumps << std::setw(6) << f.spurious << std::setw(10)
        << formatFixed(f.tip_fraction * 100.0, 2) << std::setw(9)
        << formatFixed(f.middle_residual, 2) << std::setw(9) << formatFixed(f.middle_std, 2)
        << std::setw(6) << f.violations << std::setw(11) << types.str() << std::setw(9)
        << formatFixed(f.gap_end, 1) << std::setw(6) << f.gaps << std::setw(9)
        << formatFixed(a.frames ? a.track_seconds * 1e6 / static_cast<double>(a.frames) : kNaN, 1)
        << "\n";
  }
  out << "\nlegend (lengths in mm):\n"
         "  jc_rmse, jc_max  joint-centre error against the truth, all 21 centres, every frame\n"
         "  jumps            frames with an output joint-centre step > 10 mm\n"
         "  spur             of those, steps while the truth moved < 5 mm (real data: the\n"
         "                   finger's markers relative to the palm)\n"
         "  tip<=1mm         % of visible tip-marker samples with residual <= 1 mm\n"
         "  mid_res          largest RMS residual of a finger's non-tip (*_middle) marker\n"
         "                   (the goal where the tracker fits them: ~solver/bone_markers)\n"
         "  mid_std          largest std of such a marker's distance to its output bone\n"
         "                   (the goal where it does not: an independent check)\n"
         "  viol             frames with a constraint violated by the output where the truth\n"
         "                   satisfies it (real data: violated by the output); lim/td/col:\n"
         "                   URDF limits / transdigital spread / phalanx capsules\n"
         "  gap_end          largest fingertip error at the last frame of a tip occlusion\n"
         "                   of >= 10 frames; gaps: their number\n"
         "  us/frame         mean Tracker::update wall time (not a benchmark: see\n"
         "                   hand_ik_bench_hand)\n";
  for (const AccuracyResult& a : results) {
    out << "  " << std::left << std::setw(20) << a.scenario.name << a.scenario.what << "\n";
  }
  // The issue's goals, where it sets one.
  out << "\ngoals:\n";
  // A simulated scenario run under other conditions than the issue's (--sim-noise,
  // --grasp-ratio) prints its figures against the goals without a verdict.
  bool applies = true;
  auto goal = [&](const std::string& name, const std::string& what, double value, double limit,
                  bool at_most) {
    const bool met = std::isfinite(value) && (at_most ? value <= limit : value >= limit);
    out << "  " << std::left << std::setw(20) << name << std::setw(40) << what << std::right
        << std::setw(10) << formatFixed(value, 3) << (at_most ? " <= " : " >= ") << std::left
        << std::setw(8) << formatFixed(limit, 3)
        << (!applies ? "not the issue's conditions"
            : met    ? "met"
                     : "MISSED")
        << "\n";
  };
  for (const AccuracyResult& a : results) {
    const Figures f = figures(a);
    const std::string& n = a.scenario.name;
    applies = a.scenario.issueConditions();
    if (n == "seed_grasp") {
      goal(n, "joint-centre RMSE (mm)", f.rmse, 2.0, true);
      goal(n, "joint-centre max (mm)", f.max, 12.0, true);
      goal(n, "spurious jumps", static_cast<double>(f.spurious), 0.0, true);
    } else if (n == "glove_grasp") {
      goal(n, "joint-centre RMSE (mm)", f.rmse, 1.2, true);
      goal(n, "joint-centre max (mm)", f.max, 6.0, true);
    } else if (n == "seed_flick") {
      goal(n, "joint-centre RMSE (mm)", f.rmse, 3.5, true);
    } else if (n == "seed_occluded" || n == "glove_occluded") {
      goal(n, "tip error at the end of the gap (mm)", f.gap_end, 10.0, true);
    } else if (n == "real_glove") {
      goal(n, "spurious jumps", static_cast<double>(f.spurious), 0.0, true);
      goal(n, "tip residual <= 1 mm (% of visible)", f.tip_fraction * 100.0, 99.5, false);
      if (a.bone_markers_used) {
        goal(n, "*_middle residual RMS, used (mm)", f.middle_residual, 2.0, true);
      } else {
        goal(n, "*_middle distance std, not used (mm)", f.middle_std, 2.0, true);
      }
    }
    if (a.report.has_ground_truth) {
      goal(n, "violations where the truth has none", static_cast<double>(f.violations), 0.0, true);
    }
  }
}

std::string describeSimulation(const AccuracyScenario& s) {
  std::ostringstream out;
  auto range = [&](const std::optional<std::pair<double, double>>& r) {
    if (r) {
      out << formatFixed(r->first, 3) << ".." << formatFixed(r->second, 3);
    } else {
      out << "the simulator's";
    }
  };
  out << "marker noise " << formatFixed(s.noise_sigma * kMm, 3) << " mm per axis, declared "
      << formatFixed(s.declaredNoise() * kMm, 3) << " mm; DIP/PIP ";
  range(s.grasp_ratio);
  out << ", thumb IP/MCP ";
  range(s.grasp_thumb_ratio);
  return out.str();
}

void writeAccuracyJson(std::ostream& out, const std::vector<AccuracyResult>& results) {
  // A grasp ratio range as [min, max]; null: the simulator's.
  auto ratioJson = [](const std::optional<std::pair<double, double>>& r) {
    return r ? "[" + formatJson(r->first) + ", " + formatJson(r->second) + "]"
             : std::string("null");
  };
  out << "{\n  \"rate_hz\": " << kRate << ",\n  \"scenarios\": [";
  for (std::size_t i = 0; i < results.size(); ++i) {
    const AccuracyResult& a = results[i];
    const Figures f = figures(a);
    const ConstraintViolations& v = a.report.violations;
    const bool simulated = a.scenario.simulated();
    auto counts = [&](const ViolationCount& c) {
      std::ostringstream s;
      s << "{\"output\": " << c.output << ", \"truth\": " << c.truth
        << ", \"output_only\": " << c.output_only << ", \"frames\": " << c.frames << "}";
      return s.str();
    };
    out << (i ? ",\n    " : "\n    ") << "{\"name\": \"" << a.scenario.name
        << "\", \"frames\": " << a.frames
        << ", \"has_ground_truth\": " << (a.report.has_ground_truth ? "true" : "false")
        << ", \"noise_mm\": " << (simulated ? formatJson(a.scenario.noise_sigma * kMm) : "null")
        << ", \"declared_noise_mm\": "
        << (simulated ? formatJson(a.scenario.declaredNoise() * kMm) : "null")
        << ", \"grasp_ratio\": " << (simulated ? ratioJson(a.scenario.grasp_ratio) : "null")
        << ", \"grasp_thumb_ratio\": "
        << (simulated ? ratioJson(a.scenario.grasp_thumb_ratio) : "null")
        << ", \"issue_conditions\": " << (a.scenario.issueConditions() ? "true" : "false")
        << ", \"joint_centre_rmse_mm\": " << formatJson(f.rmse)
        << ", \"joint_centre_max_mm\": " << formatJson(f.max) << ", \"jumps\": " << f.jumps
        << ", \"spurious_jumps\": " << f.spurious
        << ", \"tip_residual_le_1mm_fraction\": " << formatJson(f.tip_fraction)
        << ", \"middle_markers_used\": " << (a.bone_markers_used ? "true" : "false")
        << ", \"middle_residual_rmse_mm\": " << formatJson(f.middle_residual)
        << ", \"middle_distance_std_mm\": " << formatJson(f.middle_std)
        << ", \"violations\": " << f.violations << ", \"joint_limits\": " << counts(v.joint_limits)
        << ", \"transdigital\": " << counts(v.transdigital)
        << ", \"self_collision\": " << counts(v.self_collision) << ", \"gaps\": " << f.gaps
        << ", \"gap_end_error_max_mm\": " << formatJson(f.gap_end)
        << ", \"track_seconds\": " << formatJson(a.track_seconds)
        << ", \"total_seconds\": " << formatJson(a.total_seconds) << "}";
  }
  out << "\n  ]\n}\n";
}

}  // namespace hand_ik::tools
