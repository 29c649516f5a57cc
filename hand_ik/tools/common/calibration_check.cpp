#include "common/calibration_check.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <optional>
#include <sstream>

#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/JointState.h>

#include "common/accuracy.hpp"
#include "common/bag_util.hpp"
#include "hand_ik/io/mocap_file.hpp"

namespace hand_ik::tools {

namespace {

namespace fs = std::filesystem;
constexpr double kMm = 1000.0;
constexpr double kStart = 1.0;  // s, stamp of the first frame of a TSV/CSV range

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// [first, last] of n frames; throws when empty.
void frameRange(const CheckOptions& o, std::size_t n, long& first, long& last) {
  first = o.first;
  last = o.last < 0 ? static_cast<long>(n) - 1 : std::min(o.last, static_cast<long>(n) - 1);
  if (first < 0 || first > last) {
    throw ToolConfigError(o.recording + ": frame range " + std::to_string(o.first) + ".." +
                          std::to_string(o.last) + " is empty (" + std::to_string(n) + " frames)");
  }
}

/// The frames [first, last] of a TSV/CSV recording as an input bag (/markers).
void fileToBag(const CheckOptions& o, const std::string& path, long& first, long& last) {
  const io::Recording rec = io::readMocapFile(o.recording);
  frameRange(o, rec.frames.size(), first, last);
  AtomicBag bag(path);
  const double t0 = rec.frames[static_cast<std::size_t>(first)].time;
  for (long i = first; i <= last; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const ros::Time stamp = rosTimeFromSeconds(kStart + rec.frames[k].time - t0, "stamp");
    hand_ik_msgs::MarkerArray ma = toMarkerArray(rec, k, "mocap", stamp);
    ma.frame_number = k + 1;
    bag.write("/markers", stamp, ma);
  }
  bag.commit();
}

/// The /markers frames [first, last] of a bag (from `topic`) and its ground truth within
/// their stamps, as an input bag. Other topics (an earlier run's output) are left out.
void bagToBag(const CheckOptions& o, const std::string& path, long& first, long& last) {
  rosbag::Bag in;
  try {
    in.open(o.recording, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    throw ToolConfigError(o.recording + ": " + e.what());
  }
  std::vector<ros::Time> stamps;
  for (const rosbag::MessageInstance& mi : rosbag::View(in, rosbag::TopicQuery(o.topic))) {
    if (mi.isType<hand_ik_msgs::MarkerArray>()) stamps.push_back(mi.getTime());
  }
  if (stamps.empty()) {
    throw ToolConfigError(o.recording + ": no hand_ik_msgs/MarkerArray messages on " + o.topic);
  }
  frameRange(o, stamps.size(), first, last);
  const ros::Time from = stamps[static_cast<std::size_t>(first)];
  const ros::Time to = stamps[static_cast<std::size_t>(last)];
  AtomicBag out(path);
  long index = -1;
  for (const rosbag::MessageInstance& mi : rosbag::View(in)) {
    const std::string& topic = mi.getTopic();
    if (topic == o.topic && mi.isType<hand_ik_msgs::MarkerArray>()) {
      ++index;
      if (index >= first && index <= last) out.bag().write("/markers", mi.getTime(), mi);
    } else if ((topic == "/ground_truth/joint_states" || topic == "/ground_truth/tf") &&
               mi.getTime() >= from && mi.getTime() <= to) {
      out.bag().write(topic, mi.getTime(), mi);
    }
  }
  out.commit();
}

std::string makeWorkDir(const std::string& base) {
  if (!base.empty()) {
    fs::create_directories(base);
    return base;
  }
  std::string pattern = (fs::temp_directory_path() / "hand_ik_check_XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) {
    throw ToolConfigError("cannot create a temporary directory in " +
                          fs::temp_directory_path().string());
  }
  return pattern;
}

/// Per finger, the three bone lengths (m): distances between its joint-centre links with
/// every joint at 0.
std::array<std::array<double, 3>, kToolFingers> boneLengths(const EvalHand& hand) {
  std::vector<double> q(static_cast<std::size_t>(hand.tree.jointCount()), 0.0);
  std::vector<Eigen::Isometry3d> poses;
  hand.tree.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);
  std::array<std::array<double, 3>, kToolFingers> out{};
  for (std::size_t f = 0; f < out.size(); ++f) {
    const auto& c = hand.layout.fingers[f].centre;
    for (std::size_t b = 0; b < 3; ++b) {
      out[f][b] = (poses[static_cast<std::size_t>(c[b + 1])].translation() -
                   poses[static_cast<std::size_t>(c[b])].translation())
                      .norm();
    }
  }
  return out;
}

std::string fixed(double v, int precision) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream s;
  s << std::fixed << std::setprecision(precision) << v;
  return s.str();
}

}  // namespace

CheckResult checkCalibration(const CheckOptions& o, const hand::TrackerParams& params) {
  CheckResult r;
  r.recording = o.recording;
  r.urdf = o.urdf;
  r.limit_tolerance = o.limit_tolerance;
  const EvalHand hand = loadEvalHand(o.urdf, o.marker_map);  // validates the model first
  r.bones = boneLengths(hand);
  std::optional<EvalHand> reference;
  if (!o.reference_urdf.empty()) {
    reference = loadEvalHand(o.reference_urdf, o.marker_map);
    r.has_reference = true;
    r.reference_label = o.reference_label.empty() ? o.reference_urdf : o.reference_label;
    r.reference_limit_margin = o.reference_limit_margin;
    r.reference_bones = boneLengths(*reference);
  }
  const std::string work = makeWorkDir(o.work_dir);
  const fs::path dir = fs::path(work) / "check";
  fs::create_directories(dir);
  const std::string input = (dir / "input.bag").string();
  try {
    if (endsWith(o.recording, ".bag")) {
      bagToBag(o, input, r.first, r.last);
    } else {
      fileToBag(o, input, r.first, r.last);
    }
    AccuracyScenario s;
    s.name = "check";
    s.input_bag = input;
    s.recording_urdf = o.urdf;
    s.recording_markers = o.marker_map;
    const AccuracyResult a = runScenario(s, params, work, true);
    r.frames = a.frames;
    r.report = a.report;

    // Joints at a limit: the tracked /joint_states against the model's limits.
    for (int f = 0; f < kToolFingers; ++f) {
      for (const int j : hand.layout.fingers[static_cast<std::size_t>(f)].joint) {
        JointAtLimit jl;
        jl.joint = hand.tree.jointNames()[static_cast<std::size_t>(j)];
        jl.lower = hand.tree.lower(j);
        jl.upper = hand.tree.upper(j);
        if (reference) {
          const auto& names = reference->tree.jointNames();
          const auto it = std::find(names.begin(), names.end(), jl.joint);
          if (it == names.end()) {
            throw ToolConfigError(o.reference_urdf + " has no joint " + jl.joint);
          }
          const int k = static_cast<int>(it - names.begin());
          jl.reference_lower = reference->tree.lower(k);
          jl.reference_upper = reference->tree.upper(k);
        }
        r.joints.push_back(jl);
      }
    }
    rosbag::Bag scored((dir / "scored.bag").string(), rosbag::bagmode::Read);
    std::vector<int> column;
    for (const rosbag::MessageInstance& mi :
         rosbag::View(scored, rosbag::TopicQuery("/joint_states"))) {
      const auto js = mi.instantiate<sensor_msgs::JointState>();
      if (!js) continue;
      if (column.empty()) {
        for (const JointAtLimit& jl : r.joints) {
          int c = -1;
          for (std::size_t k = 0; k < js->name.size(); ++k) {
            if (js->name[k] == jl.joint) c = static_cast<int>(k);
          }
          if (c < 0) throw ToolConfigError("the tracker's output has no joint " + jl.joint);
          column.push_back(c);
        }
      }
      bool any = false;
      bool allowed = false;  // by the reference
      for (std::size_t k = 0; k < r.joints.size(); ++k) {
        JointAtLimit& jl = r.joints[k];
        const double q = js->position[static_cast<std::size_t>(column[k])];
        if (q <= jl.lower + o.limit_tolerance) {
          ++jl.at_lower;
          any = true;
          allowed = allowed || jl.reference_lower < jl.lower - o.reference_limit_margin;
        } else if (q >= jl.upper - o.limit_tolerance) {
          ++jl.at_upper;
          any = true;
          allowed = allowed || jl.reference_upper > jl.upper + o.reference_limit_margin;
        }
      }
      if (any) ++r.frames_at_limit;
      if (allowed) ++r.frames_at_limit_reference_allows;
    }
  } catch (...) {
    if (!o.keep) fs::remove_all(o.work_dir.empty() ? fs::path(work) : dir);
    throw;
  }
  if (!o.keep) fs::remove_all(o.work_dir.empty() ? fs::path(work) : dir);
  return r;
}

void printCheck(std::ostream& out, const CheckResult& r, const std::string& heading) {
  const EvalReport& e = r.report;
  out << heading << ": " << r.urdf << " on " << r.recording << " frames " << r.first << ".."
      << r.last << ", " << r.frames << " tracked\n";
  out << std::left << std::setw(9) << "finger" << std::right << std::setw(11) << "tip<=1mm_%"
      << std::setw(12) << "tip_rms_mm" << std::setw(12) << "tip_max_mm" << std::setw(9) << "tips"
      << std::setw(10) << "spurious" << std::setw(8) << "judged" << std::setw(12) << "jc_rmse_mm"
      << "\n";
  for (std::size_t row = 0; row < e.rows.size(); ++row) {
    if (row == kPalmRow) continue;
    const RowScore& s = e.rows[row];
    out << std::left << std::setw(9) << (row == kOverallRow ? "all" : s.name.c_str()) << std::right
        << std::setw(11) << fixed(100.0 * s.tipFractionWithin(1e-3), 2) << std::setw(12)
        << fixed(s.tip_residual.rms() * kMm, 3) << std::setw(12)
        << fixed(s.tip_residual.maxOrNaN() * kMm, 3) << std::setw(9) << s.tip_residuals.size()
        << std::setw(10) << s.spurious_jumps << std::setw(8) << s.spurious_judged << std::setw(12)
        << fixed(s.joint_centre_error.rms() * kMm, 3) << "\n";
  }
  if (!e.markers.empty()) {
    out << std::left << std::setw(16) << "marker" << std::right << std::setw(18)
        << "distance_mean_mm" << std::setw(17) << "distance_std_mm" << std::setw(17)
        << "residual_rms_mm" << std::setw(9) << "samples"
        << "\n";
    for (const MarkerConsistency& m : e.markers) {
      out << std::left << std::setw(16) << m.label << std::right << std::setw(18)
          << fixed(m.distance.mean() * kMm, 3) << std::setw(17)
          << fixed(m.distance.stddev() * kMm, 3) << std::setw(17)
          << fixed(m.residual.rms() * kMm, 3) << std::setw(9) << m.distance.count << "\n";
    }
  }
  out << "at a limit: " << r.frames_at_limit << " of " << r.frames
      << " frames with a finger joint within " << r.limit_tolerance << " rad of a limit\n";
  auto reference = [&](double limit) {
    if (!r.has_reference) return std::string();
    std::ostringstream s;
    s << " (reference " << limit << ")";
    return s.str();
  };
  for (const JointAtLimit& j : r.joints) {
    if (j.at_lower > 0) {
      out << "  " << j.joint << " lower " << j.lower << " rad" << reference(j.reference_lower)
          << ": " << j.at_lower << " frames\n";
    }
    if (j.at_upper > 0) {
      out << "  " << j.joint << " upper " << j.upper << " rad" << reference(j.reference_upper)
          << ": " << j.at_upper << " frames\n";
    }
  }
  if (!r.has_reference) return;
  out << "reference " << r.reference_label << ": " << r.frames_at_limit_reference_allows
      << " frames with a finger joint at a limit the reference allows (wider by > "
      << r.reference_limit_margin << " rad)\n";
  out << std::left << std::setw(9) << "bones_mm" << std::right << std::setw(24) << "checked"
      << std::setw(24) << "reference" << std::setw(10) << "max_diff"
      << "\n";
  double worst = 0.0;
  for (std::size_t f = 0; f < r.bones.size(); ++f) {
    std::ostringstream a;
    std::ostringstream b;
    double d = 0.0;
    for (std::size_t k = 0; k < 3; ++k) {
      a << (k ? " " : "") << fixed(r.bones[f][k] * kMm, 2);
      b << (k ? " " : "") << fixed(r.reference_bones[f][k] * kMm, 2);
      d = std::max(d, std::abs(r.bones[f][k] - r.reference_bones[f][k]));
    }
    worst = std::max(worst, d);
    out << std::left << std::setw(9) << e.rows[f].name << std::right << std::setw(24) << a.str()
        << std::setw(24) << b.str() << std::setw(10) << fixed(d * kMm, 2) << "\n";
  }
  out << "largest bone-length difference: " << fixed(worst * kMm, 2) << " mm\n";
}

}  // namespace hand_ik::tools
