// hand_ik_calibrate: fits the hand model to a subject from a recording (Qualisys TSV, plain
// CSV, or a bag of hand_ik_msgs/MarkerArray) and writes a subject URDF and marker map.
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>

#include "common/calibration_check.hpp"
#include "hand_ik/hand/calibration.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "hand_ik/io/mocap_file.hpp"

namespace {

constexpr const char* kUsage =
    "Usage: hand_ik_calibrate INPUT -o SUBJECT.urdf [--map-out SUBJECT_MARKERS.yaml]\n"
    "                         [--report REPORT.csv|REPORT.yaml]\n"
    "                         [--markers MAP.yaml] [--side right|left]\n"
    "                         [--hand-length M] [--hand-breadth M] [--first N] [--last N]\n"
    "                         [--topic /markers] [--quantile Q] [--palm-offset] [--no-skin-slide]\n"
    "                         [--palm-offset-min-spread RAD] [--palm-offset-max-error MM]\n"
    "                         [--check OTHER [--check-first N] [--check-last N]\n"
    "                          [--check-baseline URDF [--check-baseline-markers MAP]]]\n"
    "\n"
    "Fits the anthropometric hand (hand_ik_make_urdf) to one subject: hand scale from the\n"
    "palm markers' distances, palm-marker placement (shape; translation relative to the\n"
    "finger roots where the tips' reach envelope shows it), each finger's bone lengths from\n"
    "the largest root-to-tip-marker distances seen, each finger's roll relative to the palm\n"
    "markers, each *_middle marker's offset from its bone and the joint limits (the\n"
    "anthropometric range joined with the subject's, plus a reading margin; never narrowed;\n"
    "the rest posture is kept), each with\n"
    "its standard error (see docs/hand_model.md). It prints every parameter it sets with\n"
    "its nominal value, fitted value, standard error (\"not estimated\" where the step has\n"
    "none) and status (fitted, nominal kept and why, widened). The recording\n"
    "should show every finger fully extended at least a few times.\n"
    "\n"
    "  INPUT             Qualisys TSV (.tsv), plain CSV (.csv) or a bag (.bag) with\n"
    "                    hand_ik_msgs/MarkerArray on --topic (default /markers)\n"
    "  -o FILE           subject URDF to write\n"
    "  --map-out FILE    subject marker map to write (default: FILE with .urdf -> _markers.yaml)\n"
    "  --report FILE     also write the parameter table (every parameter: unit, nominal,\n"
    "                    fitted, standard error, status, note; m and rad) as CSV (.csv) or\n"
    "                    YAML (.yaml, .yml)\n"
    "  --markers FILE    marker map (default: the package's config/markers_glove.yaml)\n"
    "  --side S          right (default) or left\n"
    "  --hand-length M   nominal hand length to start from (default 0.19)\n"
    "  --hand-breadth M  nominal hand breadth (default 0.085)\n"
    "  --first N --last N  use frames N..N (0-based, inclusive; default: all)\n"
    "  --quantile Q      quantile of root-to-tip distances taken as extended (default 1)\n"
    "  --palm-offset     fit the finger roots' placement relative to the palm markers\n"
    "                    (step 3a, off by default: it does not help on the shared recording)\n"
    "  --palm-offset-min-spread RAD  least RMS spread of the extended tips' directions\n"
    "                    for a component of the root offset to be fitted (default 0.12)\n"
    "  --palm-offset-max-error MM  largest standard error of a fitted component\n"
    "                    (default 0.5 mm); the others keep the nominal layout\n"
    "  --no-skin-slide   the *_middle markers rigid on their bones: no skin slide fitted\n"
    "                    (step 6b, on by default; docs/hand_model.md, \"Skin slide\");\n"
    "                    --skin-slide, the default, is accepted\n"
    "  --check OTHER     then track OTHER (TSV, CSV or bag, as INPUT) with the written\n"
    "                    URDF and map (hand::Tracker, default TrackerParams) and print its\n"
    "                    figures: tip residual (% of visible frames <= 1 mm, RMS, max) and\n"
    "                    spurious jumps per finger, each *_middle marker's distance to its\n"
    "                    bone (mean, std) and residual, the joint-centre RMSE where OTHER\n"
    "                    is a hand_ik_sim bag, and the frames with a joint at a limit;\n"
    "                    OTHER's frames are also calibrated on their own, and the two fits'\n"
    "                    bone lengths and limits compared (docs/tools.md)\n"
    "  --check-baseline URDF  then track OTHER with URDF too (e.g. the nominal hand, or a\n"
    "                    simulated subject's true URDF) and print the same figures\n"
    "  --check-baseline-markers MAP  its marker map (default: --markers)\n"
    "  --check-first N --check-last N  frames of OTHER to track (0-based, inclusive;\n"
    "                    default: all); OTHER may be INPUT itself (its other half)\n"
    "  -h, --help        this text\n"
    "\n"
    "Exit status: 0 calibrated (and checked, whatever the figures), 1 error (unreadable\n"
    "input, empty frame range, a value that is not a number, a --report FILE that is not\n"
    ".csv, .yaml or .yml, a fit that fails), 2 unknown option, an option given twice or no\n"
    "INPUT / -o.\n";

[[noreturn]] void fail(const std::string& msg) {
  std::cerr << "hand_ik_calibrate: " << msg << "\n";
  std::exit(1);
}

double number(const std::string& flag, const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (text.empty() || used != text.size() || !std::isfinite(v))
    fail(flag + " needs a finite number, got '" + text + "'");
  return v;
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

const Eigen::Vector3d kMissing =
    Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());

/// Frames by model marker index; `period` receives the mean frame period (s, 0 if unknown).
std::vector<std::vector<Eigen::Vector3d>> readFileFrames(const std::string& path,
                                                         const hand_ik::hand::HandModel& model,
                                                         double& period) {
  const hand_ik::io::Recording rec = hand_ik::io::readMocapFile(path);
  std::vector<int> column(model.markerCount(), -1);
  std::string missing;
  for (int m = 0; m < model.markerCount(); ++m) {
    const auto idx = rec.findLabel(model.markerLabel(m));
    if (idx) {
      column[m] = static_cast<int>(*idx);
    } else {
      missing += " '" + model.markerLabel(m) + "'";
    }
  }
  if (!missing.empty())
    std::cerr << "hand_ik_calibrate: warning: " << path << " has no" << missing << "\n";
  std::vector<std::vector<Eigen::Vector3d>> frames;
  for (const auto& f : rec.frames) {
    std::vector<Eigen::Vector3d> out(model.markerCount(), kMissing);
    for (int m = 0; m < model.markerCount(); ++m) {
      if (column[m] >= 0 && !f.markers[column[m]].occluded) out[m] = f.markers[column[m]].position;
    }
    frames.push_back(out);
  }
  period = rec.frames.size() > 1 ? (rec.frames.back().time - rec.frames.front().time) /
                                       static_cast<double>(rec.frames.size() - 1)
                                 : 0.0;
  return frames;
}

std::vector<std::vector<Eigen::Vector3d>> readBagFrames(const std::string& path,
                                                        const std::string& topic,
                                                        const hand_ik::hand::HandModel& model,
                                                        double& period) {
  rosbag::Bag bag;
  try {
    bag.open(path, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    fail(path + ": " + e.what());
  }
  std::vector<std::vector<Eigen::Vector3d>> frames;
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  double t_first = 0.0, t_last = 0.0;
  for (const rosbag::MessageInstance& mi : view) {
    const auto msg = mi.instantiate<hand_ik_msgs::MarkerArray>();
    if (!msg) continue;
    if (frames.empty()) t_first = mi.getTime().toSec();
    t_last = mi.getTime().toSec();
    std::vector<Eigen::Vector3d> out(model.markerCount(), kMissing);
    for (const auto& mk : msg->markers) {
      const int m = model.markerIndex(mk.label);
      if (m < 0 || mk.occluded) continue;
      out[m] = Eigen::Vector3d(mk.position.x, mk.position.y, mk.position.z);
    }
    frames.push_back(out);
  }
  if (frames.empty()) fail(path + ": no hand_ik_msgs/MarkerArray messages on " + topic);
  period = frames.size() > 1 ? (t_last - t_first) / static_cast<double>(frames.size() - 1) : 0.0;
  return frames;
}

/// The frames [first, last] of `path` (last < 0: to the end) by `model`'s marker index;
/// `end` receives the last frame used.
hand_ik::hand::CalibrationInput readInput(const std::string& path, const std::string& topic,
                                          const hand_ik::hand::HandModel& model, long first,
                                          long last, long& end) {
  hand_ik::hand::CalibrationInput in;
  in.frames = endsWith(path, ".bag") ? readBagFrames(path, topic, model, in.frame_period)
                                     : readFileFrames(path, model, in.frame_period);
  const long n = static_cast<long>(in.frames.size());
  end = last < 0 ? n - 1 : std::min(last, n - 1);
  if (first < 0 || first > end)
    fail(path + ": frame range " + std::to_string(first) + ".." + std::to_string(end) +
         " is empty");
  in.frames = std::vector<std::vector<Eigen::Vector3d>>(in.frames.begin() + first,
                                                        in.frames.begin() + end + 1);
  return in;
}

/// The report as a table: lengths in mm (labelled), angles in rad.
void printReport(std::ostream& out, const std::vector<hand_ik::hand::ReportedParameter>& report) {
  out << std::left << std::setw(34) << "parameter" << std::setw(7) << "unit" << std::right
      << std::setw(11) << "nominal" << std::setw(11) << "fitted" << std::setw(15) << "+- error"
      << "  status (how, or why kept)\n";
  for (const hand_ik::hand::ReportedParameter& p : report) {
    // Lengths in mm, skin slides in mm/rad.
    const bool metres = p.unit == "m" || p.unit == "m/rad";
    const double k = metres ? 1e3 : 1.0;
    auto cell = [&](double v) {
      std::ostringstream o;
      o << std::fixed << std::setprecision(metres ? 3 : 4) << v * k;
      return o.str();
    };
    out << std::left << std::setw(34) << p.name << std::setw(7)
        << (p.unit == "m"       ? "mm"
            : p.unit == "m/rad" ? "mm/rad"
                                : p.unit)
        << std::right << std::setw(11) << cell(p.nominal) << std::setw(11) << cell(p.value)
        << std::setw(15)
        << (std::isfinite(p.standard_error) ? cell(p.standard_error) : "not estimated") << "  "
        << hand_ik::hand::statusName(p.status) << " (" << p.note << ")\n";
  }
}

}  // namespace

int main(int argc, char** argv) {
  namespace hh = hand_ik::hand;
  std::string input, output, map_out, report, topic = "/markers";
  std::string markers = std::string(HAND_IK_CONFIG_DIR) + "/markers_glove.yaml";
  hh::Side side = hh::Side::kRight;
  double length = hh::kDefaultHandLength, breadth = hh::kDefaultHandBreadth;
  long first = 0, last = -1;
  hand_ik::tools::CheckOptions check;
  std::string baseline, baseline_markers;
  hh::CalibrationParams params;
  std::set<std::string> given;  // options seen: one given twice is a bad command line
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) fail(a + " needs a value");
      return argv[++i];
    };
    if (a.size() > 1 && a[0] == '-' && !given.insert(a == "-o" ? "--output" : a).second) {
      std::cerr << "hand_ik_calibrate: option '" << (a == "-o" ? "--output" : a)
                << "' given twice (give it once)\n";
      return 2;
    }
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else if (a == "-o" || a == "--output") {
      output = value();
    } else if (a == "--map-out") {
      map_out = value();
    } else if (a == "--markers") {
      markers = value();
    } else if (a == "--side") {
      const std::string s = value();
      if (s != "right" && s != "left") fail("--side must be right or left, got '" + s + "'");
      side = s == "right" ? hh::Side::kRight : hh::Side::kLeft;
    } else if (a == "--hand-length") {
      length = number(a, value());
    } else if (a == "--hand-breadth") {
      breadth = number(a, value());
    } else if (a == "--first") {
      first = static_cast<long>(number(a, value()));
    } else if (a == "--last") {
      last = static_cast<long>(number(a, value()));
    } else if (a == "--topic") {
      topic = value();
    } else if (a == "--quantile") {
      params.tip_distance_quantile = number(a, value());
    } else if (a == "--palm-offset") {
      params.fit_palm_offset = true;
    } else if (a == "--skin-slide") {
      params.fit_skin_slide = true;
    } else if (a == "--no-skin-slide") {
      params.fit_skin_slide = false;
    } else if (a == "--palm-offset-min-spread") {
      params.palm_offset_min_spread = number(a, value());
    } else if (a == "--palm-offset-max-error") {
      params.palm_offset_max_error = number(a, value()) * 1e-3;
    } else if (a == "--report") {
      report = value();
      if (!endsWith(report, ".csv") && !endsWith(report, ".yaml") && !endsWith(report, ".yml"))
        fail("--report needs a .csv, .yaml or .yml file, got '" + report + "'");
    } else if (a == "--check") {
      check.recording = value();
    } else if (a == "--check-baseline") {
      baseline = value();
    } else if (a == "--check-baseline-markers") {
      baseline_markers = value();
    } else if (a == "--check-first") {
      check.first = static_cast<long>(number(a, value()));
    } else if (a == "--check-last") {
      check.last = static_cast<long>(number(a, value()));
    } else if (!a.empty() && a[0] == '-') {
      std::cerr << "hand_ik_calibrate: unknown option '" << a << "'\n" << kUsage;
      return 2;
    } else if (input.empty()) {
      input = a;
    } else {
      fail("more than one INPUT ('" + input + "', '" + a + "')");
    }
  }
  if (input.empty() || output.empty()) {
    std::cerr << kUsage;
    return 2;
  }
  if (map_out.empty()) {
    map_out = endsWith(output, ".urdf") ? output.substr(0, output.size() - 5) : output;
    map_out += "_markers.yaml";
  }
  try {
    const hh::HandDimensions nominal = hh::anthropometricDimensions(length, breadth);
    const hh::HandModel model =
        hh::HandModel::fromUrdfString(hh::makeHandUrdf(nominal, side), hh::loadMarkerMap(markers));
    long end = 0;
    const hh::CalibrationInput in = readInput(input, topic, model, first, last, end);
    const hh::CalibrationResult r = hh::calibrate(model, nominal, in, params);
    for (const auto& [path, text] :
         {std::pair{output, r.urdf}, std::pair{map_out, r.marker_map_yaml}}) {
      std::ofstream file(path);
      file << text;
      if (!file.flush()) fail("cannot write '" + path + "'");
    }
    std::cout << "frames " << first << ".." << end << ", palm frames used " << r.palm_frames
              << ", median palm fit rms " << r.palm_fit_rms * 1e3 << " mm\n"
              << "scale " << r.scale << " (hand length " << r.dimensions.hand_length
              << " m, breadth " << r.dimensions.hand_breadth << " m)\n";
    for (int f = 0; f < hh::kFingers; ++f) {
      std::cout << hh::fingerName(hh::fingerAt(f)) << ": root-to-tip " << r.root_to_tip[f] * 1e3
                << " mm, unreachable " << r.unreachable_fraction[f] * 100.0 << " % of frames\n";
    }
    printReport(std::cout, r.report);
    for (const std::string& w : r.warnings)
      std::cerr << "hand_ik_calibrate: warning: " << w << "\n";
    if (!report.empty()) {
      std::ofstream file(report);
      file << (endsWith(report, ".csv")
                   ? hh::reportCsv(r.report)
                   : hh::reportYaml(r.report, "hand_ik_calibrate report of " + input + " frames " +
                                                  std::to_string(first) + ".." +
                                                  std::to_string(end) + " (" + output + ")"));
      if (!file.flush()) fail("cannot write '" + report + "'");
    }
    std::cout << "wrote " << output << " and " << map_out
              << (report.empty() ? std::string() : " and " + report) << "\n";
    if (!check.recording.empty()) {
      check.urdf = output;
      check.marker_map = map_out;
      check.topic = topic;
      // OTHER's own calibration (the same fit on the checked frames) is the reference: do
      // the two fits agree, and which limits would it have allowed?
      long check_end = 0;
      const hh::CalibrationInput other =
          readInput(check.recording, topic, model, check.first, check.last, check_end);
      const std::string own = (std::filesystem::temp_directory_path() /
                               ("hand_ik_calibrate_own_" + std::to_string(getpid()) + ".urdf"))
                                  .string();
      try {
        std::ofstream(own) << hh::calibrate(model, nominal, other, params).urdf;
        check.reference_urdf = own;
        check.reference_label = "(" + check.recording + "'s own calibration)";
      } catch (const hh::CalibrationError& e) {
        std::cerr << "hand_ik_calibrate: warning: " << check.recording
                  << " cannot be calibrated on its own (" << e.what()
                  << "): no reference for the check\n";
      }
      try {
        hand_ik::tools::printCheck(std::cout,
                                   hand_ik::tools::checkCalibration(check, hh::TrackerParams{}));
        if (!baseline.empty()) {
          hand_ik::tools::CheckOptions b = check;
          b.urdf = baseline;
          b.marker_map = baseline_markers.empty() ? markers : baseline_markers;
          b.reference_urdf.clear();
          hand_ik::tools::printCheck(
              std::cout, hand_ik::tools::checkCalibration(b, hh::TrackerParams{}), "baseline");
        }
      } catch (...) {
        std::filesystem::remove(own);
        throw;
      }
      std::filesystem::remove(own);
    }
  } catch (const std::exception& e) {
    fail(e.what());
  }
  return 0;
}
