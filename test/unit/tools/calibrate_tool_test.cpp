// hand_ik_calibrate end to end: calibrate on one simulated run of the protocol
// (--motion calibration), then --check another run of the same subject, and of a subject
// of another hand length; the printed figures are parsed and compared with what the bags
// hold (frames, visible tips) and with each other (the wrong subject tracks worse).
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>

#include "common/calibration_check.hpp"
#include "common/sim.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/urdf_generator.hpp"

namespace {

namespace fs = std::filesystem;

std::string temp(const std::string& name) {
  return (fs::path(::testing::TempDir()) / ("hand_ik_calibrate_tool_" + name)).string();
}

/// Runs `args` through hand_ik_calibrate; stdout into `out`; returns the exit status.
int calibrate(const std::string& args, std::string& out) {
  const std::string log = temp("stdout.txt");
  const int status = std::system(
      (std::string(HAND_IK_CALIBRATE_EXE) + " " + args + " > '" + log + "' 2>/dev/null").c_str());
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  out = s.str();
  fs::remove(log);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

struct Row {
  double tip_percent{NAN}, tip_rms{NAN}, tip_max{NAN}, jc_rmse{NAN};
  long tips{-1}, spurious{-1}, judged{-1};
};
struct Middle {
  double mean{NAN}, std{NAN}, residual{NAN};
  long samples{-1};
};
struct Bones {
  std::array<double, 3> checked{}, reference{};
  double max_diff{NAN};
};
struct Check {
  long first{-1}, last{-1}, tracked{-1}, at_limit{-1}, reference_allows{-1};
  std::map<std::string, Bones> bones;  // thumb .. little
  double largest_bone_difference{NAN};
  std::map<std::string, Row> rows;  // thumb .. little, all
  std::map<std::string, Middle> middle;
};

double num(const std::string& s) {
  return s == "-" ? NAN : std::stod(s);
}

/// The figures printCheck writes (docs/tools.md, "hand_ik_calibrate --check").
/// `heading`: "check", or "baseline" (--check-baseline's table).
Check parse(const std::string& out, const std::string& heading = "check") {
  Check c;
  std::istringstream lines(out);
  std::string line;
  bool in_check = false;
  bool in_bones = false;
  while (std::getline(lines, line)) {
    std::istringstream w(line);
    std::string first;
    w >> first;
    if (first == "check:" || first == "baseline:") {
      in_check = first == heading + ":";
      in_bones = false;
      if (!in_check) continue;
      // HEADING: URDF on OTHER frames N..M, K tracked
      std::string word, range, tracked;
      while (w >> word && word != "frames") {
      }
      w >> range >> tracked;
      const auto dots = range.find("..");
      c.first = std::stol(range.substr(0, dots));
      c.last = std::stol(range.substr(dots + 2));
      c.tracked = std::stol(tracked);
      continue;
    }
    if (!in_check) continue;
    if (first == "bones_mm") {
      in_bones = true;
      continue;
    }
    if (in_bones && first != "largest") {
      Bones b;
      for (double& v : b.checked) w >> v;
      for (double& v : b.reference) w >> v;
      w >> b.max_diff;
      c.bones[first] = b;
      continue;
    }
    if (first == "largest") {
      std::string skip;
      w >> skip >> skip >> c.largest_bone_difference;
      continue;
    }
    if (first == "reference") {  // reference (NAME's own calibration): N frames ...
      std::string word;
      while (w >> word && word.back() != ':') {
      }
      w >> c.reference_allows;
      continue;
    }
    static const std::vector<std::string> rows = {"thumb", "index",  "middle",
                                                  "ring",  "little", "all"};
    if (std::find(rows.begin(), rows.end(), first) != rows.end()) {
      std::string a, b, d, e;
      Row r;
      w >> a >> b >> d >> r.tips >> r.spurious >> r.judged >> e;
      r.tip_percent = num(a);
      r.tip_rms = num(b);
      r.tip_max = num(d);
      r.jc_rmse = num(e);
      c.rows[first] = r;
    } else if (first.size() > 7 && first.substr(first.size() - 7) == "_middle") {
      std::string a, b, d;
      Middle m;
      w >> a >> b >> d >> m.samples;
      m.mean = num(a);
      m.std = num(b);
      m.residual = num(d);
      c.middle[first] = m;
    } else if (first == "at") {
      std::string a, limit;
      w >> a >> limit >> c.at_limit;
    }
  }
  return c;
}

/// Per finger (thumb .. little), frames in which the bag's tip marker is visible.
std::array<long, 5> visibleTips(const std::string& bag_path) {
  static const std::array<std::string, 5> labels = {"thumb_tip", "index_tip", "middle_tip",
                                                    "ring_tip", "little_tip"};
  std::array<long, 5> n{};
  rosbag::Bag bag(bag_path, rosbag::bagmode::Read);
  for (const rosbag::MessageInstance& m : rosbag::View(bag, rosbag::TopicQuery("/markers"))) {
    const auto ma = m.instantiate<hand_ik_msgs::MarkerArray>();
    for (const auto& mk : ma->markers) {
      for (std::size_t f = 0; f < labels.size(); ++f) n[f] += mk.label == labels[f] && !mk.occluded;
    }
  }
  return n;
}

class CalibrateTool : public ::testing::Test {
 protected:
  static hand_ik::tools::SimOptions subject(double hand_length, std::uint64_t seed) {
    hand_ik::tools::SimOptions o;
    o.urdf = "config/urdf/hand_right.urdf";
    o.marker_map = "config/markers_glove.yaml";
    o.rate = 100.0;
    o.noise_sigma = 0.0005;
    o.hand_length = hand_length;
    o.seed = seed;
    return o;
  }
  static void SetUpTestSuite() {
    hand_ik::tools::SimOptions calib = subject(0.2, 1);
    calib.motions = {hand_ik::tools::Motion::kCalibration};
    calib.duration = hand_ik::tools::calibrationPassDuration(calib);
    (void)hand_ik::tools::simulateToBag(calib, temp("calib.bag"));
    // Another take of the same subject (grasps and contacts it was not calibrated on, with
    // occlusion bursts), and the same take of a subject 0.02 m shorter, simulated from its
    // own URDF (the anthropometric hand of that length, as hand_ik_bench_accuracy's
    // subjects) so that --check-baseline can track it with the truth.
    {
      std::ofstream(temp("true_wrong.urdf")) << hand_ik::hand::makeHandUrdf(
          hand_ik::hand::anthropometricDimensions(
              0.18, hand_ik::hand::kDefaultHandBreadth * 0.18 / hand_ik::hand::kDefaultHandLength),
          hand_ik::hand::Side::kRight, "test_calibrate_tool");
    }
    for (const auto& [name, length] : {std::pair{"other", 0.2}, std::pair{"wrong", 0.18}}) {
      hand_ik::tools::SimOptions o = subject(length, 2);
      if (std::string(name) == "wrong") {
        o.urdf = temp("true_wrong.urdf");
        o.hand_length.reset();
      }
      o.motions = hand_ik::tools::parseMotions("grasp,pinch");
      o.duration = 12.0;
      o.occlusion_probability = 0.002;
      (void)hand_ik::tools::simulateToBag(o, temp(std::string(name) + ".bag"));
    }
  }
  static void TearDownTestSuite() {
    for (const char* f :
         {"calib.bag", "other.bag", "wrong.bag", "true_wrong.urdf", "s.urdf", "s_markers.yaml"}) {
      fs::remove(temp(f));
    }
  }
  static std::string args(const std::string& check) {
    return "'" + temp("calib.bag") + "' -o '" + temp("s.urdf") + "' --check '" + temp(check) + "'";
  }
};

TEST_F(CalibrateTool, ChecksAnotherTakeOfTheSameSubject) {
  std::string out;
  ASSERT_EQ(calibrate(args("other.bag"), out), 0) << out;
  const Check c = parse(out);
  ASSERT_EQ(c.tracked, 1201) << out;  // 12 s at 100 Hz
  EXPECT_EQ(c.first, 0);
  EXPECT_EQ(c.last, 1200);
  ASSERT_EQ(c.rows.size(), 6u) << out;
  // Every visible tip is scored: the tip samples are the bag's visible tip markers.
  const std::array<long, 5> visible = visibleTips(temp("other.bag"));
  long all = 0;
  const std::array<std::string, 5> fingers = {"thumb", "index", "middle", "ring", "little"};
  for (std::size_t f = 0; f < fingers.size(); ++f) {
    EXPECT_EQ(c.rows.at(fingers[f]).tips, visible[f]) << fingers[f];
    all += visible[f];
  }
  EXPECT_EQ(c.rows.at("all").tips, all);
  EXPECT_LT(all, 5 * 1201) << "the take has occlusions";
  const Row& r = c.rows.at("all");
  EXPECT_GE(r.tip_percent, 80.0) << out;
  EXPECT_LT(r.tip_rms, 2.0) << out;
  EXPECT_GE(r.tip_max, r.tip_rms);
  EXPECT_GT(r.judged, 1000);
  EXPECT_TRUE(std::isfinite(r.jc_rmse)) << "the sim bag's ground truth is scored";
  EXPECT_LT(r.jc_rmse, 8.0) << out;
  // The glove's five *_middle markers, each with its distance to its bone.
  ASSERT_EQ(c.middle.size(), 5u) << out;
  for (const auto& [label, m] : c.middle) {
    EXPECT_GT(m.samples, 1000) << label;
    EXPECT_GT(m.mean, 3.0) << label;  // on the back of the phalanx, not inside it
    EXPECT_LT(m.mean, 25.0) << label;
    EXPECT_GE(m.std, 0.0) << label;
    EXPECT_TRUE(std::isfinite(m.residual)) << label;
  }
  EXPECT_GE(c.at_limit, 0);
  EXPECT_LE(c.at_limit, c.tracked);
  // Against the take's own calibration: both fits' bones, their largest difference.
  ASSERT_EQ(c.bones.size(), 5u) << out;
  double largest = 0.0;
  for (const auto& [finger, b] : c.bones) {
    double d = 0.0;
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_GT(b.checked[k], 15.0) << finger;  // mm: a phalanx of a 0.2 m hand
      EXPECT_LT(b.checked[k], 65.0) << finger;
      d = std::max(d, std::abs(b.checked[k] - b.reference[k]));
    }
    EXPECT_NEAR(b.max_diff, d, 0.011) << finger;  // printed to 0.01 mm
    largest = std::max(largest, b.max_diff);
  }
  EXPECT_NEAR(c.largest_bone_difference, largest, 0.011);
  EXPECT_GE(c.reference_allows, 0);
  EXPECT_LE(c.reference_allows, c.at_limit);
}

/// A copy of `urdf` with every joint limit moved outwards by `widen` (rad).
std::string widened(const std::string& urdf, double widen) {
  std::ifstream in(urdf);
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  for (const auto& [key, sign] :
       {std::pair{std::string("lower=\""), -1.0}, std::pair{std::string("upper=\""), 1.0}}) {
    for (std::size_t p = text.find(key); p != std::string::npos; p = text.find(key, p + 1)) {
      const std::size_t a = p + key.size();
      const std::size_t b = text.find('"', a);
      const double v = std::stod(text.substr(a, b - a)) + sign * widen;
      std::ostringstream o;
      o.precision(17);
      o << v;
      text.replace(a, b - a, o.str());
    }
  }
  const std::string path = temp("widened.urdf");
  std::ofstream(path) << text;
  return path;
}

// The reference comparison: the same model as reference allows nothing further; a model
// whose every limit is 0.1 rad wider allows every frame at a limit; bones compared.
TEST_F(CalibrateTool, ReferenceLimitsAreCompared) {
  hand_ik::tools::CheckOptions o;
  o.urdf = "config/urdf/hand_right.urdf";
  o.marker_map = "config/markers_glove.yaml";
  o.recording = temp("wrong.bag");
  o.reference_urdf = o.urdf;
  const hand_ik::tools::CheckResult same =
      hand_ik::tools::checkCalibration(o, hand_ik::hand::TrackerParams{});
  ASSERT_GT(same.frames_at_limit, 0u);
  EXPECT_EQ(same.frames_at_limit_reference_allows, 0u);
  for (std::size_t f = 0; f < same.bones.size(); ++f) {
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(same.bones[f][k], same.reference_bones[f][k]);
      EXPECT_GT(same.bones[f][k], 0.015);
    }
  }
  o.reference_urdf = widened(o.urdf, 0.1);
  const hand_ik::tools::CheckResult wide =
      hand_ik::tools::checkCalibration(o, hand_ik::hand::TrackerParams{});
  fs::remove(o.reference_urdf);
  EXPECT_EQ(wide.frames_at_limit, same.frames_at_limit);  // the same tracking
  EXPECT_EQ(wide.frames_at_limit_reference_allows, wide.frames_at_limit);
  std::size_t at_limit = 0;
  for (const auto& j : wide.joints) {
    EXPECT_NEAR(j.reference_lower, j.lower - 0.1, 1e-12) << j.joint;
    EXPECT_NEAR(j.reference_upper, j.upper + 0.1, 1e-12) << j.joint;
    at_limit += j.at_lower + j.at_upper;
  }
  EXPECT_GE(at_limit, wide.frames_at_limit);  // a frame may have several joints at a limit
}

TEST_F(CalibrateTool, AWrongSubjectChecksWorse) {
  std::string good_out;
  std::string bad_out;
  ASSERT_EQ(calibrate(args("other.bag"), good_out), 0);
  ASSERT_EQ(calibrate(args("wrong.bag"), bad_out), 0);
  const Row good = parse(good_out).rows.at("all");
  const Row bad = parse(bad_out).rows.at("all");
  EXPECT_LT(bad.tip_percent, good.tip_percent - 10.0) << good_out << bad_out;
  EXPECT_GT(bad.tip_rms, 1.5 * good.tip_rms) << good_out << bad_out;
  EXPECT_GT(bad.jc_rmse, good.jc_rmse) << good_out << bad_out;
}

// --check-baseline: the same take tracked with the subject's true URDF (the one simulated)
// too; its figures are printed as a second table, and the true model tracks the wrong
// subject's take better than the calibration of another subject does.
TEST_F(CalibrateTool, PrintsABaseline) {
  std::string out;
  ASSERT_EQ(
      calibrate(args("wrong.bag") + " --check-baseline '" + temp("true_wrong.urdf") + "'", out), 0)
      << out;
  const Check checked = parse(out);
  const Check baseline = parse(out, "baseline");
  ASSERT_EQ(baseline.tracked, checked.tracked) << out;
  ASSERT_EQ(baseline.rows.size(), 6u) << out;
  EXPECT_EQ(baseline.rows.at("all").tips, checked.rows.at("all").tips);
  EXPECT_LT(baseline.rows.at("all").jc_rmse, checked.rows.at("all").jc_rmse) << out;
  EXPECT_GT(baseline.rows.at("all").tip_percent, checked.rows.at("all").tip_percent) << out;
  EXPECT_EQ(baseline.bones.size(), 0u) << "no reference for the baseline";
  // The checked table is the same as without the baseline.
  std::string plain;
  ASSERT_EQ(calibrate(args("wrong.bag"), plain), 0);
  EXPECT_EQ(parse(plain).rows.at("all").tip_rms, checked.rows.at("all").tip_rms);
}

/// One row of the parameter table hand_ik_calibrate prints (docs/hand_model.md, "Subject
/// calibration"): lengths in mm, angles in rad; error NaN for "not estimated".
struct ReportRow {
  std::string unit;
  double nominal{NAN}, value{NAN}, error{NAN};
  std::string status;  // "fitted", "nominal kept", "widened", "from coupling"
};

/// The printed table, by parameter name, in order of appearance (`order`).
std::map<std::string, ReportRow> parseTable(const std::string& out,
                                            std::vector<std::string>& order) {
  std::map<std::string, ReportRow> rows;
  std::istringstream lines(out);
  std::string line;
  bool in_table = false;
  while (std::getline(lines, line)) {
    std::istringstream w(line);
    std::string name;
    w >> name;
    if (name == "parameter") {
      in_table = true;
      continue;
    }
    if (!in_table) continue;
    if (name == "wrote") break;
    ReportRow r;
    std::string nominal, value, error;
    w >> r.unit >> nominal >> value >> error;
    r.nominal = std::stod(nominal);
    r.value = std::stod(value);
    if (error == "not") {
      w >> error;  // "estimated"
    } else {
      r.error = std::stod(error);
    }
    std::string rest;
    std::getline(w, rest);
    const std::size_t a = rest.find_first_not_of(' ');
    const std::size_t b = rest.find(" (");
    r.status = rest.substr(a, b - a);
    order.push_back(name);
    rows[name] = r;
  }
  return rows;
}

/// The --report CSV: name -> {unit, nominal, value, standard_error (NaN if empty), status}.
std::map<std::string, ReportRow> parseCsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "name,unit,nominal,value,standard_error,status,note");
  std::map<std::string, ReportRow> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> field;
    std::string f;
    bool quoted = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
      const char c = line[i];
      if (quoted && c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        f += '"';
        ++i;
      } else if (c == '"') {
        quoted = !quoted;
      } else if (c == ',' && !quoted) {
        field.push_back(f);
        f.clear();
      } else {
        f += c;
      }
    }
    field.push_back(f);
    EXPECT_EQ(field.size(), 7u) << line;
    if (field.size() != 7u) continue;
    ReportRow r;
    r.unit = field[1];
    r.nominal = std::stod(field[2]);
    r.value = std::stod(field[3]);
    r.error = field[4].empty() ? NAN : std::stod(field[4]);
    r.status = field[5];
    rows[field[0]] = r;
  }
  return rows;
}

std::string readText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The report: every parameter calibration sets is a row with finite values; the rest
// offsets, which no take determines, are "nominal kept" at their nominal value; --report
// writes the same rows, and its numbers are those of the URDF and marker map written.
TEST_F(CalibrateTool, ReportsEveryParameter) {
  const std::string report = temp("report.csv");
  std::string out;
  ASSERT_EQ(
      calibrate("'" + temp("calib.bag") + "' -o '" + temp("s.urdf") + "' --report '" + report + "'",
                out),
      0)
      << out;
  std::vector<std::string> order;
  const std::map<std::string, ReportRow> table = parseTable(out, order);
  // The parameters, named independently of the tool: hand, palm markers, palm offset, then
  // per finger root, bone scale and lengths, roll, rest offsets, tip and middle markers
  // (glove layout), joint limits.
  std::vector<std::string> expected = {"hand.scale", "hand.length", "hand.breadth"};
  for (const char* m : {"hand_top", "hand_left", "hand_right"})
    for (const char* a : {"x", "y", "z"}) expected.push_back(std::string(m) + "." + a);
  for (const char* a : {"x", "y", "z"}) expected.push_back(std::string("palm_offset.") + a);
  const std::array<std::string, 5> fingers = {"thumb", "index", "middle", "ring", "little"};
  for (std::size_t f = 0; f < fingers.size(); ++f) {
    const std::string& n = fingers[f];
    for (const char* a : {"x", "y", "z"}) expected.push_back(n + ".root." + a);
    expected.push_back(n + ".bone_scale");
    const std::array<std::string, 3> bones =
        f == 0 ? std::array<std::string, 3>{"metacarpal", "proximal", "distal"}
               : std::array<std::string, 3>{"proximal", "intermediate", "distal"};
    for (const std::string& b : bones) expected.push_back(n + "." + b + "_length");
    expected.push_back(n + ".roll");
    expected.push_back(n + ".rest_offset.abduction");
    expected.push_back(n + ".rest_offset.flexion");
    for (const char* a : {"x", "y", "z"}) expected.push_back(n + "_tip." + a);
    for (const char* c : {"radius", "angle", "lateral"}) expected.push_back(n + "_middle." + c);
    for (const char* c : {"x", "y", "z"}) expected.push_back(n + "_middle.skin_slide." + c);
    const std::array<std::string, 4> joints =
        f == 0 ? std::array<std::string, 4>{"cmc_abduction", "cmc_flexion", "mcp", "ip"}
               : std::array<std::string, 4>{"mcp_abduction", "mcp_flexion", "pip", "dip"};
    for (const std::string& j : joints) {
      expected.push_back(n + "_" + j + ".lower");
      expected.push_back(n + "_" + j + ".upper");
    }
  }
  EXPECT_EQ(order, expected) << out;
  int fitted_with_error = 0;
  for (const std::string& name : expected) {
    ASSERT_EQ(table.count(name), 1u) << name << "\n" << out;
    const ReportRow& r = table.at(name);
    EXPECT_TRUE(std::isfinite(r.nominal) && std::isfinite(r.value)) << name;
    EXPECT_TRUE(r.unit == "mm" || r.unit == "rad" || r.unit == "1" || r.unit == "mm/rad")
        << name << " " << r.unit;
    EXPECT_TRUE(r.status == "fitted" || r.status == "nominal kept" || r.status == "widened" ||
                r.status == "from coupling")
        << name << " '" << r.status << "'";
    if (r.status == "fitted" && std::isfinite(r.error)) {
      EXPECT_GT(r.error, 0.0) << name;
      ++fitted_with_error;
    }
    if (r.status == "widened") {
      EXPECT_TRUE(name.size() > 6 && (name.substr(name.size() - 6) == ".lower" ||
                                      name.substr(name.size() - 6) == ".upper"))
          << name;
      EXPECT_GT(std::abs(r.value - r.nominal), 1e-4) << name;
    }
  }
  EXPECT_GE(fitted_with_error, 10) << "the *_middle radius and lateral carry standard errors";
  for (const std::string& n : fingers) {
    for (const char* j : {".rest_offset.abduction", ".rest_offset.flexion"}) {
      const ReportRow& r = table.at(n + j);
      EXPECT_EQ(r.status, "nominal kept") << n << j;
      EXPECT_EQ(r.value, r.nominal) << n << j;
    }
    EXPECT_EQ(table.at(n + ".bone_scale").status, "fitted") << n;
    EXPECT_TRUE(std::isnan(table.at(n + ".bone_scale").error)) << "a reach has no error model";
  }
  EXPECT_EQ(table.at("thumb.roll").status, "nominal kept");
  EXPECT_EQ(table.at("palm_offset.x").status, "nominal kept") << "step 3a is off by default";

  // The CSV holds the same rows as the table, in m and rad, to the table's precision.
  const std::map<std::string, ReportRow> csv = parseCsv(report);
  ASSERT_EQ(csv.size(), table.size());
  for (const auto& [name, t] : table) {
    ASSERT_EQ(csv.count(name), 1u) << name;
    const ReportRow& c = csv.at(name);
    const bool lengths = c.unit == "m" || c.unit == "m/rad";  // printed in mm, mm/rad
    const double k = lengths ? 1e3 : 1.0;
    EXPECT_EQ(t.unit, c.unit == "m" ? "mm" : c.unit == "m/rad" ? "mm/rad" : c.unit) << name;
    EXPECT_NEAR(c.value * k, t.value, 0.51e-3 * (lengths ? 1.0 : 0.1)) << name;
    EXPECT_NEAR(c.nominal * k, t.nominal, 0.51e-3 * (lengths ? 1.0 : 0.1)) << name;
    EXPECT_EQ(std::isnan(c.error), std::isnan(t.error)) << name;
    EXPECT_EQ(c.status, t.status) << name;
  }

  // The written URDF and marker map hold the reported values (URDF: 6 decimals).
  const hand_ik::hand::HandModel model = hand_ik::hand::HandModel::fromUrdfString(
      readText(temp("s.urdf")), hand_ik::hand::loadMarkerMap(temp("s_markers.yaml")));
  constexpr double kUrdf = 5e-6;  // m, rad: the URDF's rounding, through FK
  int compared = 0;
  auto same = [&](const std::string& name, double urdf_value, double tolerance = -1.0) {
    ASSERT_EQ(csv.count(name), 1u) << name;
    EXPECT_NEAR(csv.at(name).value, urdf_value, tolerance < 0.0 ? kUrdf : tolerance) << name;
    ++compared;
  };
  const std::array<std::array<std::string, 3>, 2> bone_names = {
      {{"metacarpal", "proximal", "distal"}, {"proximal", "intermediate", "distal"}}};
  for (int f = 0; f < hand_ik::hand::kFingers; ++f) {
    const auto finger = hand_ik::hand::fingerAt(f);
    const hand_ik::hand::FingerModel& fm = model.finger(finger);
    const std::string n = hand_ik::hand::fingerName(finger);
    for (int b = 0; b < 3; ++b)
      same(n + "." + bone_names[f == 0 ? 0 : 1][static_cast<std::size_t>(b)] + "_length",
           fm.bone_length[static_cast<std::size_t>(b)]);
    for (int j = 0; j < hand_ik::hand::kFingerJoints; ++j) {
      const std::string jn =
          hand_ik::hand::fingerJointName(finger, static_cast<hand_ik::hand::FingerJoint>(j));
      same(jn + ".lower", fm.lower[static_cast<std::size_t>(j)]);
      same(jn + ".upper", fm.upper[static_cast<std::size_t>(j)]);
    }
    const char* const axes[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) {
      same(n + ".root." + axes[a], model.palm().finger_root[static_cast<std::size_t>(f)][a]);
      same(n + "_tip." + axes[a], model.marker(fm.tip_marker).offset_in_bone[a]);
    }
    const Eigen::Vector3d mid = model.marker(fm.middle_marker).offset_in_bone;
    same(n + "_middle.radius", std::hypot(mid.x(), mid.z()));
    // The angle of a point rounded to 1e-6 m per axis, at the marker's radius.
    same(n + "_middle.angle", std::atan2(mid.z(), mid.x()), kUrdf / std::hypot(mid.x(), mid.z()));
    same(n + "_middle.lateral", mid.y());
    for (int a = 0; a < 3; ++a)
      same(n + "_middle.skin_slide." + axes[a], model.marker(fm.middle_marker).slide_in_bone[a]);
  }
  for (int k = 0; k < hand_ik::hand::kPalmMarkers; ++k) {
    const std::string label = model.markerLabel(model.palm().marker[static_cast<std::size_t>(k)]);
    const char* const axes[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
      same(label + "." + axes[a], model.palm().marker_position[static_cast<std::size_t>(k)][a]);
  }
  EXPECT_EQ(compared, 5 * (3 + 8 + 3 + 3 + 3 + 3) + 9);
  fs::remove(report);

  // YAML too; an unknown extension is refused.
  const std::string yaml = temp("report.yaml");
  ASSERT_EQ(
      calibrate("'" + temp("calib.bag") + "' -o '" + temp("s.urdf") + "' --report '" + yaml + "'",
                out),
      0);
  const std::string text = readText(yaml);
  fs::remove(yaml);
  EXPECT_NE(text.find("parameters:\n  - {name: \"hand.scale\""), std::string::npos) << text;
  EXPECT_EQ(
      calibrate("'" + temp("calib.bag") + "' -o '" + temp("s.urdf") + "' --report x.txt", out), 1);
}

TEST_F(CalibrateTool, ChecksAFrameRangeAndFailsClearly) {
  std::string out;
  ASSERT_EQ(calibrate(args("other.bag") + " --check-first 100 --check-last 599", out), 0) << out;
  const Check c = parse(out);
  EXPECT_EQ(c.first, 100);
  EXPECT_EQ(c.last, 599);
  EXPECT_EQ(c.tracked, 500);
  EXPECT_LE(c.rows.at("index").tips, 500);
  EXPECT_EQ(calibrate(args("other.bag") + " --check-first 2000", out), 1);  // empty range
  EXPECT_EQ(calibrate(args("no_such.bag"), out), 1);
  EXPECT_EQ(calibrate(args("other.bag") + " --check-last x", out), 1);
  EXPECT_EQ(calibrate(args("other.bag") + " --check-middle 3", out), 2);
  // An option given twice is a bad command line (the last one used to win silently).
  EXPECT_EQ(calibrate(args("other.bag") + " --check-first 100 --check-first 200", out), 2);
}

}  // namespace
