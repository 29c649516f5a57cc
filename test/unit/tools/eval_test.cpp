// hand_ik_eval: a ground-truth bag scored against itself is perfect; known perturbations
// (a link offset by 2 mm for N frames, a joint by 3 degrees for M frames, NaNs, dropped and
// reordered frames, latency) are reported as exactly that. Bags are built here with the
// rosbag API from forward kinematics of the shipped URDF.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <geometry_msgs/TransformStamped.h>
#include <hand_ik_msgs/HandStatus.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <sensor_msgs/JointState.h>
#include <tf2_msgs/TFMessage.h>

#include "common/accuracy.hpp"
#include "common/bag_util.hpp"
#include "common/eval.hpp"
#include "common/sim.hpp"
#include "common/urdf_tree.hpp"
#include "hand_ik/hand/urdf_generator.hpp"

namespace {

namespace fs = std::filesystem;
using hand_ik::tools::EvalHand;
using hand_ik::tools::EvalOptions;
using hand_ik::tools::EvalReport;
using hand_ik::tools::kOverallRow;
using hand_ik::tools::kPalmRow;
using hand_ik::tools::transformMsg;

constexpr const char* kUrdf = "config/urdf/hand_right.urdf";
constexpr const char* kMarkers = "config/markers_glove.yaml";
constexpr int kFrames = 200;
constexpr double kRate = 100.0;
constexpr double kStart = 10.0;
constexpr int kIndex = 1;

std::string tempBag(const std::string& name) {
  return (fs::path(::testing::TempDir()) / ("hand_ik_eval_test_" + name + ".bag")).string();
}

/// What the "solver output" of a synthetic bag looks like relative to the truth.
struct Spec {
  bool ground_truth{true};
  bool flat_output_tf{false};  // every link as a child of mocap (else the URDF tree)
  double latency{0.0};         // receipt time - stamp of the output
  /// Edit the output of frame i: link poses in mocap (flat only), joint angles by URDF index.
  std::function<void(int, std::vector<Eigen::Isometry3d>&, std::vector<double>&)> perturb;
  /// Edit the ground truth of frame i (link poses in mocap, angles by URDF index) before the
  /// markers and the output are made from it.
  std::function<void(int, std::vector<Eigen::Isometry3d>&, std::vector<double>&)> perturb_truth;
  std::function<bool(int)> drop_output;  // true: no output for frame i
  int swap_output_after{-1};             // write output i+1 before output i
  double marker_unit{1.0};               // 1000: /markers in millimetres
  std::function<bool(int)> skip_input;   // true: no /markers for frame i
  bool write_status{false};              // /hand_ik/status: index PREDICTED in frames < 10
  /// Edit the measured marker positions of frame i (label -> position).
  std::function<void(int, hand_ik_msgs::MarkerArray&)> perturb_markers;
};

/// Slow motion within joint limits: < 1 mm per frame for every link.
std::vector<double> anglesAt(const hand_ik::tools::UrdfTree& tree, int i) {
  std::vector<double> q(static_cast<std::size_t>(tree.jointCount()));
  const double t = i / kRate;
  for (int j = 0; j < tree.jointCount(); ++j) {
    const double mid = 0.5 * (tree.lower(j) + tree.upper(j));
    const double amp = std::min(0.2, 0.4 * (tree.upper(j) - tree.lower(j)));
    q[static_cast<std::size_t>(j)] = mid + amp * std::sin(2.0 * M_PI * 0.25 * t + 0.3 * j);
  }
  return q;
}

Eigen::Isometry3d rootAt(int i) {
  const double t = i / kRate;
  Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
  r.translation() = Eigen::Vector3d(0.3 + 0.02 * t, -0.1 + 0.01 * std::sin(t), 1.0);
  r.rotate(Eigen::AngleAxisd(0.2 * t, Eigen::Vector3d(0.3, 0.5, 1.0).normalized()));
  return r;
}

void writeBag(const std::string& path, const EvalHand& hand, const Spec& spec) {
  const auto& tree = hand.tree;
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  std::vector<Eigen::Isometry3d> poses;
  const ros::Time first(kStart);
  if (!spec.flat_output_tf) {
    tf2_msgs::TFMessage statics;
    std::vector<Eigen::Isometry3d> rest;
    for (const auto& l : tree.links()) {
      if (l.parent >= 0 && l.joint < 0) {
        statics.transforms.push_back(transformMsg(
            l.origin, tree.links()[static_cast<std::size_t>(l.parent)].name, l.name, first));
      }
    }
    bag.write("/tf_static", first, statics);
  }
  struct Out {
    ros::Time receipt;
    sensor_msgs::JointState js;
    tf2_msgs::TFMessage tf;
  };
  std::vector<Out> outs;
  for (int i = 0; i < kFrames; ++i) {
    const ros::Time stamp(kStart + i / kRate);
    std::vector<double> q = anglesAt(tree, i);
    tree.forwardKinematics(q, rootAt(i), poses);
    if (spec.perturb_truth) spec.perturb_truth(i, poses, q);
    hand_ik_msgs::MarkerArray markers;
    markers.header.stamp = stamp;
    markers.header.frame_id = "mocap";
    markers.frame_number = static_cast<std::uint64_t>(i);
    for (const auto& m : hand.markers) {
      hand_ik_msgs::Marker mk;
      mk.label = m.label;
      const Eigen::Vector3d p = poses[static_cast<std::size_t>(m.link_index)].translation();
      mk.position.x = p.x() * spec.marker_unit;
      mk.position.y = p.y() * spec.marker_unit;
      mk.position.z = p.z() * spec.marker_unit;
      markers.markers.push_back(mk);
    }
    if (spec.perturb_markers) spec.perturb_markers(i, markers);
    if (!(spec.skip_input && spec.skip_input(i))) bag.write("/markers", stamp, markers);
    if (spec.write_status) {
      hand_ik_msgs::HandStatus st;
      st.header.stamp = stamp;
      st.status = i < 10 ? hand_ik_msgs::HandStatus::PREDICTED : hand_ik_msgs::HandStatus::OK;
      for (const char* f : {"thumb", "index", "middle", "ring", "little"}) {
        hand_ik_msgs::FingerStatus fs;
        fs.name = f;
        fs.status = (i < 10 && std::string(f) == "index") ? hand_ik_msgs::FingerStatus::PREDICTED
                                                          : hand_ik_msgs::FingerStatus::CONVERGED;
        st.fingers.push_back(fs);
      }
      bag.write("/hand_ik/status", stamp, st);
    }
    if (spec.ground_truth) {
      sensor_msgs::JointState js;
      js.header.stamp = stamp;
      js.name = tree.jointNames();
      js.position = q;
      bag.write("/ground_truth/joint_states", stamp, js);
      tf2_msgs::TFMessage tf;
      for (std::size_t l = 0; l < tree.links().size(); ++l) {
        tf.transforms.push_back(transformMsg(poses[l], "mocap", tree.links()[l].name, stamp));
      }
      bag.write("/ground_truth/tf", stamp, tf);
    }
    if (spec.drop_output && spec.drop_output(i)) continue;
    std::vector<double> q_out = q;
    std::vector<Eigen::Isometry3d> p_out = poses;
    if (spec.perturb) spec.perturb(i, p_out, q_out);
    Out o;
    o.receipt = stamp + ros::Duration(spec.latency);
    o.js.header.stamp = stamp;
    o.js.name = tree.jointNames();
    o.js.position = q_out;
    for (std::size_t l = 0; l < tree.links().size(); ++l) {
      const auto& link = tree.links()[l];
      if (spec.flat_output_tf) {
        o.tf.transforms.push_back(transformMsg(p_out[l], "mocap", link.name, stamp));
      } else if (link.parent < 0) {
        o.tf.transforms.push_back(transformMsg(p_out[l], "mocap", link.name, stamp));
      } else if (link.joint >= 0) {
        const auto& parent = p_out[static_cast<std::size_t>(link.parent)];
        o.tf.transforms.push_back(transformMsg(
            parent.inverse() * p_out[l], tree.links()[static_cast<std::size_t>(link.parent)].name,
            link.name, stamp));
      }
    }
    outs.push_back(o);
  }
  if (spec.swap_output_after >= 0) {
    std::swap(outs[static_cast<std::size_t>(spec.swap_output_after)].receipt,
              outs[static_cast<std::size_t>(spec.swap_output_after) + 1].receipt);
  }
  std::stable_sort(outs.begin(), outs.end(),
                   [](const Out& a, const Out& b) { return a.receipt < b.receipt; });
  for (const Out& o : outs) {
    bag.write("/joint_states", o.receipt, o.js);
    bag.write("/tf", o.receipt, o.tf);
  }
}

// A ratio against a still truth (a finger the motion does not move: its truth's jerk is
// rounding error) is not a figure: NaN, printed "-", instead of 10^14.
TEST(EvalRow, JerkRatioNeedsAMovingTruth) {
  hand_ik::tools::RowScore row;
  row.jerk_samples = 100;
  row.jerk_sq_output = 100 * 400.0 * 400.0;  // 400 m/s^3 RMS
  row.jerk_sq_truth = 100 * 200.0 * 200.0;   // 200 m/s^3 RMS
  EXPECT_NEAR(row.jerkRatio(), 2.0, 1e-12);
  row.jerk_sq_truth = 100 * 1e-9 * 1e-9;
  EXPECT_TRUE(std::isnan(row.jerkRatio()));
  row.jerk_sq_truth = 100 * 0.5 * hand_ik::tools::kStillJerk * hand_ik::tools::kStillJerk;
  EXPECT_TRUE(std::isnan(row.jerkRatio()));
  row.jerk_sq_truth = 100 * 2.0 * hand_ik::tools::kStillJerk * hand_ik::tools::kStillJerk;
  EXPECT_TRUE(std::isfinite(row.jerkRatio()));
}

class Eval : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    hand_ = new EvalHand(hand_ik::tools::loadEvalHand(kUrdf, kMarkers));
  }
  static void TearDownTestSuite() { delete hand_; }
  EvalReport score(const std::string& name, const Spec& spec, EvalOptions opt = {}) {
    const std::string path = tempBag(name);
    writeBag(path, *hand_, spec);
    EvalReport r = hand_ik::tools::evaluateBag(path, *hand_, opt);
    fs::remove(path);
    return r;
  }
  static EvalHand* hand_;
};
EvalHand* Eval::hand_ = nullptr;

TEST_F(Eval, GroundTruthAgainstItselfIsPerfect) {
  const EvalReport r = score("self", Spec{});
  EXPECT_TRUE(r.has_ground_truth);
  EXPECT_EQ(r.reference_frames, static_cast<std::size_t>(kFrames));
  EXPECT_EQ(r.output_frames, static_cast<std::size_t>(kFrames));
  EXPECT_EQ(r.matched_truth_frames, static_cast<std::size_t>(kFrames));
  EXPECT_EQ(r.dropped_frames, 0u);
  EXPECT_EQ(r.out_of_order_frames, 0u);
  EXPECT_EQ(r.tf_lookup_failures, 0u);
  for (const auto& row : r.rows) {
    SCOPED_TRACE(row.name);
    EXPECT_LT(row.joint_centre_error.maxOrNaN(), 1e-9);
    EXPECT_GT(row.joint_centre_error.count, 0u);
    if (row.name != "palm") {
      EXPECT_LT(row.joint_angle_error.maxOrNaN(), 1e-12);
      EXPECT_LT(row.tip_residual.maxOrNaN(), 1e-9);
      EXPECT_GT(row.tip_residual.count, 0u);
      EXPECT_LT(row.boneLengthStd(), 1e-9);
    }
    EXPECT_NEAR(row.jerkRatio(), 1.0, 1e-3);
    EXPECT_EQ(row.jumps, 0u);
    EXPECT_EQ(row.spurious_jumps, 0u);
    EXPECT_EQ(row.nan_count, 0u);
    if (row.name != "palm") {
      EXPECT_DOUBLE_EQ(row.tipFractionWithin(1e-3), 1.0);
      EXPECT_EQ(row.spurious_judged, static_cast<std::size_t>(kFrames - 1));
    }
  }
  // Every finger's middle marker is rigid on its bone: zero spread, zero residual.
  ASSERT_EQ(r.markers.size(), 5u);
  for (const auto& m : r.markers) {
    EXPECT_EQ(m.distance.count, static_cast<std::size_t>(kFrames)) << m.label;
    EXPECT_LT(m.distance.stddev(), 1e-9) << m.label;
    EXPECT_EQ(m.residual.count, static_cast<std::size_t>(kFrames)) << m.label;
    EXPECT_LT(m.residual.maxOrNaN(), 1e-9) << m.label;
  }
  // The output is the truth: whatever the truth violates, nothing is output-only.
  for (const auto* v : {&r.violations.joint_limits, &r.violations.transdigital,
                        &r.violations.self_collision, &r.violations.any}) {
    EXPECT_EQ(v->frames, static_cast<std::size_t>(kFrames));
    EXPECT_EQ(v->output, v->truth);
    EXPECT_EQ(v->output_only, 0u);
  }
  EXPECT_EQ(r.violations.joint_limits.truth, 0u);  // the motion stays within the limits
  EXPECT_NEAR(r.latency.mean(), 0.0, 1e-9);
}

TEST_F(Eval, LinkOffsetAndJointErrorAreReportedExactly) {
  // index_tip offset by 2 mm in frames [50, 100); index_pip by 3 degrees in [20, 60).
  constexpr int kLinkFrames = 50;
  constexpr int kJointFrames = 40;
  const int tip = hand_->tree.requireLink("index_tip");
  const int pip = hand_->tree.requireJoint("index_pip");
  Spec spec;
  spec.flat_output_tf = true;
  spec.perturb = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>& q) {
    if (i >= 50 && i < 50 + kLinkFrames) {
      p[static_cast<std::size_t>(tip)].translation() += Eigen::Vector3d(0.0, 0.002, 0.0);
    }
    if (i >= 20 && i < 20 + kJointFrames) q[static_cast<std::size_t>(pip)] += 3.0 * M_PI / 180.0;
  };
  EvalOptions opt;
  opt.jump_threshold = 0.0015;  // the motion moves < 1 mm per frame; the offset 2 mm
  const EvalReport r = score("perturbed", spec, opt);
  const auto& index = r.rows[kIndex];
  EXPECT_NEAR(index.joint_centre_error.maxOrNaN(), 0.002, 1e-12);
  EXPECT_NEAR(index.joint_centre_error.rms(), 0.002 * std::sqrt(kLinkFrames / (kFrames * 4.0)),
              1e-12);
  EXPECT_NEAR(r.rows[kOverallRow].joint_centre_error.rms(),
              0.002 * std::sqrt(kLinkFrames / (kFrames * 21.0)), 1e-12);
  EXPECT_NEAR(index.joint_angle_error.maxOrNaN(), 3.0 * M_PI / 180.0, 1e-12);
  EXPECT_NEAR(index.joint_angle_error.rms(),
              3.0 * M_PI / 180.0 * std::sqrt(kJointFrames / (kFrames * 4.0)), 1e-12);
  EXPECT_NEAR(r.rows[kOverallRow].joint_angle_error.rms(),
              3.0 * M_PI / 180.0 * std::sqrt(kJointFrames / (kFrames * 20.0)), 1e-12);
  EXPECT_EQ(index.jumps, 2u);  // on at frame 50, off at frame 100
  EXPECT_EQ(r.rows[kOverallRow].jumps, 2u);
  for (int f = 0; f <= kPalmRow; ++f) {
    if (f == kIndex) continue;
    SCOPED_TRACE(r.rows[f].name);
    EXPECT_LT(r.rows[f].joint_centre_error.maxOrNaN(), 1e-9);
    EXPECT_EQ(r.rows[f].jumps, 0u);
    if (f < kPalmRow) {
      EXPECT_LT(r.rows[f].joint_angle_error.maxOrNaN(), 1e-12);
    }
  }
  // The tip link is not the tip marker's bone: the residual stays 0.
  EXPECT_LT(index.tip_residual.maxOrNaN(), 1e-9);
  // The offset tip makes the distal bone length vary.
  EXPECT_GT(index.boneLengthRange(), 1e-4);
  EXPECT_GT(index.jerkRatio(), 10.0);
}

TEST_F(Eval, NanDroppedReorderedAndLatency) {
  const int ring_dip = hand_->tree.requireJoint("ring_dip");
  Spec spec;
  spec.latency = 0.004;
  spec.perturb = [&](int i, std::vector<Eigen::Isometry3d>&, std::vector<double>& q) {
    if (i == 7 || i == 8) q[static_cast<std::size_t>(ring_dip)] = std::nan("");
  };
  spec.drop_output = [](int i) { return i == 30 || i == 31 || i == 150; };
  spec.swap_output_after = 100;
  const EvalReport r = score("faults", spec);
  EXPECT_EQ(r.rows[3].nan_count, 2u);
  EXPECT_EQ(r.rows[kOverallRow].nan_count, 2u);
  EXPECT_EQ(r.rows[kIndex].nan_count, 0u);
  EXPECT_EQ(r.dropped_frames, 3u);
  EXPECT_EQ(r.output_frames, static_cast<std::size_t>(kFrames - 3));
  EXPECT_EQ(r.out_of_order_frames, 1u);
  // One message was received 10 ms early, one 10 ms late; the rest 4 ms after the stamp.
  EXPECT_NEAR(r.latency_p50, 0.004, 1e-6);
  EXPECT_NEAR(r.latency.max, 0.014, 1e-6);
  EXPECT_NEAR(r.latency.mean(), 0.004, 1e-6);
}

TEST_F(Eval, WithoutGroundTruthReportsConsistency) {
  Spec spec;
  spec.ground_truth = false;
  // The index middle marker moves 3 mm further from its bone in 20 frames.
  spec.perturb_markers = [](int i, hand_ik_msgs::MarkerArray& m) {
    if (i < 100 || i >= 120) return;
    for (auto& mk : m.markers) {
      if (mk.label == "index_middle") mk.position.z += 0.003;
    }
  };
  const EvalReport r = score("nogt", spec);
  EXPECT_FALSE(r.has_ground_truth);
  EXPECT_EQ(r.rows[kOverallRow].joint_centre_error.count, 0u);
  EXPECT_TRUE(std::isnan(r.rows[kOverallRow].jerkRatio()));
  EXPECT_TRUE(std::isfinite(r.rows[kOverallRow].jerkRms()));
  for (int f = 0; f < 5; ++f) EXPECT_LT(r.rows[f].boneLengthStd(), 1e-9);
  for (const auto& m : r.markers) {
    if (m.label == "index_middle") {
      EXPECT_GT(m.distance.range(), 1e-4);
      EXPECT_LT(m.distance.range(), 0.003 + 1e-9);
    } else {
      EXPECT_LT(m.distance.stddev(), 1e-9) << m.label;
    }
  }
  EXPECT_GT(r.rows[kIndex].markerSpreadStd(), 1e-5);
  std::ostringstream table;
  hand_ik::tools::printTable(table, r);
  EXPECT_NE(table.str().find("consistency"), std::string::npos);
}

TEST_F(Eval, MillimetreMarkersInputGapsAndStatus) {
  Spec spec;
  spec.marker_unit = 1000.0;
  spec.skip_input = [](int i) { return i == 40 || i == 41 || i == 42; };
  spec.write_status = true;
  EvalOptions opt;
  opt.marker_scale = 0.001;
  const EvalReport r = score("mm", spec, opt);
  EXPECT_LT(r.rows[kOverallRow].tip_residual.maxOrNaN(), 1e-9);
  EXPECT_EQ(r.rows[kOverallRow].tip_residual.count, 5u * (kFrames - 3));
  EXPECT_EQ(r.input_frame_gaps, 3u);
  EXPECT_EQ(r.reference_frames, static_cast<std::size_t>(kFrames - 3));
  EXPECT_EQ(r.status_counts.at("PREDICTED"), 10u);
  EXPECT_EQ(r.status_counts.at("OK"), static_cast<std::size_t>(kFrames - 10));
  EXPECT_EQ(r.rows[kIndex].finger_status.at("PREDICTED"), 10u);
  EXPECT_EQ(r.rows[kIndex].finger_status.at("CONVERGED"), static_cast<std::size_t>(kFrames - 10));
  EXPECT_EQ(r.rows[0].finger_status.count("PREDICTED"), 0u);
  EXPECT_EQ(r.rows[kOverallRow].finger_status.at("CONVERGED"), 5u * kFrames - 10u);
  // Read as metres, the same bag's residuals are large.
  const EvalReport wrong = score("mm_as_m", spec);
  EXPECT_GT(wrong.rows[kOverallRow].tip_residual.rms(), 1.0);
}

int run(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST_F(Eval, ExecutableWritesTableJsonCsvAndPlots) {
  const std::string bag = tempBag("exe");
  writeBag(bag, *hand_, Spec{});
  const fs::path dir = fs::path(::testing::TempDir()) / "hand_ik_eval_test_out";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string json = (dir / "r.json").string();
  const std::string csv = (dir / "r.csv").string();
  const std::string table = (dir / "table.txt").string();
  ASSERT_EQ(run(std::string(HAND_IK_EVAL_EXE) + " '" + bag + "' --urdf " + kUrdf + " --markers " +
                kMarkers + " --json '" + json + "' --csv '" + csv + "' --plots '" +
                (dir / "plots").string() + "' > '" + table + "'"),
            0);
  // The JSON parses and says the run is perfect.
  EXPECT_EQ(run("python3 -c \"import json,sys; d=json.load(open('" + json +
                "')); sys.exit(0 if d['rows']['overall']['joint_centre_rmse_mm'] < 1e-6 and "
                "d['frames']['dropped'] == 0 else 1)\""),
            0);
  std::ifstream c(csv);
  std::string header;
  std::getline(c, header);
  EXPECT_EQ(header.rfind("row,joint_centre_rmse_mm,", 0), 0u) << header;
  for (const char* png : {"error_over_time.png", "tip_trace.png"}) {
    EXPECT_GT(fs::file_size(dir / "plots" / png), 1000u) << png;
  }
  std::ifstream t(table);
  std::stringstream s;
  s << t.rdbuf();
  EXPECT_NE(s.str().find("overall"), std::string::npos);
  EXPECT_EQ(run(std::string(HAND_IK_EVAL_EXE) + " --help > /dev/null"), 0);
  EXPECT_EQ(run(std::string(HAND_IK_EVAL_EXE) + " '" + bag + "' --urdf no_such.urdf 2>/dev/null"),
            1);
  fs::remove(bag);
  fs::remove_all(dir);
}

/// Adds `offset` to every link of the index finger (index_*, not the marker links).
void shiftIndex(const EvalHand& hand, std::vector<Eigen::Isometry3d>& p,
                const Eigen::Vector3d& offset) {
  for (std::size_t l = 0; l < hand.tree.links().size(); ++l) {
    if (hand.tree.links()[l].name.rfind("index_", 0) == 0) p[l].translation() += offset;
  }
}

TEST_F(Eval, SpuriousJumpsAgainstTheTruth) {
  const Eigen::Vector3d step(0.0, 0.012, 0.0);  // 12 mm: a jump at the 10 mm threshold
  // The output's index steps away for frame 50 only while the truth moves < 1 mm a frame:
  // two jumps (out at 50, back at 51), both spurious.
  Spec flip;
  flip.flat_output_tf = true;
  flip.perturb = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>&) {
    if (i == 50) shiftIndex(*hand_, p, step);
  };
  const EvalReport a = score("flip", flip);
  EXPECT_EQ(a.rows[kIndex].jumps, 2u);
  EXPECT_EQ(a.rows[kIndex].spurious_jumps, 2u);
  EXPECT_EQ(a.rows[kOverallRow].spurious_jumps, 2u);
  for (int f = 0; f < 5; ++f) {
    if (f != kIndex) {
      EXPECT_EQ(a.rows[f].spurious_jumps, 0u) << f;
    }
  }
  // At the old 20 mm threshold these are no jumps at all.
  EvalOptions coarse;
  coarse.jump_threshold = 0.02;
  EXPECT_EQ(score("flip20", flip, coarse).rows[kIndex].spurious_jumps, 0u);

  // The truth itself steps 12 mm at frame 50 and stays, and the output follows it: one
  // jump, not spurious.
  Spec follow;
  follow.flat_output_tf = true;
  follow.perturb_truth = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>&) {
    if (i >= 50) shiftIndex(*hand_, p, step);
  };
  const EvalReport b = score("follow", follow);
  EXPECT_EQ(b.rows[kIndex].jumps, 1u);
  EXPECT_EQ(b.rows[kIndex].spurious_jumps, 0u);
  EXPECT_EQ(b.rows[kOverallRow].spurious_jumps, 0u);
}

TEST_F(Eval, SpuriousJumpsWithoutTruthUseTheMarkersRelativeToThePalm) {
  const Eigen::Vector3d step(0.0, 0.012, 0.0);
  Spec flip;
  flip.ground_truth = false;
  flip.flat_output_tf = true;
  flip.perturb = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>&) {
    if (i == 50) shiftIndex(*hand_, p, step);
  };
  const EvalReport a = score("flip_markers", flip);
  EXPECT_FALSE(a.has_ground_truth);
  EXPECT_EQ(a.rows[kIndex].jumps, 2u);
  EXPECT_EQ(a.rows[kIndex].spurious_jumps, 2u);
  EXPECT_EQ(a.rows[kIndex].spurious_judged, static_cast<std::size_t>(kFrames - 1));
  // The index markers move with it from frame 50 on (the finger really moved): not spurious.
  Spec moved = flip;
  moved.perturb = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>&) {
    if (i >= 50) shiftIndex(*hand_, p, step);
  };
  moved.perturb_markers = [&](int i, hand_ik_msgs::MarkerArray& ma) {
    if (i < 50) return;
    for (auto& mk : ma.markers) {
      if (mk.label.find("index") == std::string::npos) continue;
      mk.position.y += step.y();
    }
  };
  const EvalReport b = score("moved_markers", moved);
  EXPECT_EQ(b.rows[kIndex].jumps, 1u);
  EXPECT_EQ(b.rows[kIndex].spurious_jumps, 0u);
  // The whole hand translating 12 mm in a frame is no spurious jump either (the palm's
  // rigid motion is removed from both).
  Spec hand_moves;
  hand_moves.ground_truth = false;
  hand_moves.perturb_truth = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>&) {
    if (i >= 50) {
      for (auto& pose : p) pose.translation() += step;
    }
  };
  const EvalReport c = score("hand_moves", hand_moves);
  EXPECT_EQ(c.rows[kIndex].jumps, 1u);
  EXPECT_EQ(c.rows[kOverallRow].spurious_jumps, 0u);
}

TEST_F(Eval, ConstraintViolationsOfTheOutputWhereTheTruthHasNone) {
  const int abduction = hand_->tree.requireJoint("index_mcp_abduction");
  const double beyond = hand_->tree.upper(abduction) + 0.05;
  // Joint limit: the output's index abduction 0.05 rad past its upper limit in frames
  // [20, 30); the truth within limits.
  Spec limit;
  limit.perturb = [&](int i, std::vector<Eigen::Isometry3d>&, std::vector<double>& q) {
    if (i >= 20 && i < 30) q[static_cast<std::size_t>(abduction)] = beyond;
  };
  const EvalReport a = score("limit", limit);
  EXPECT_EQ(a.violations.joint_limits.output, 10u);
  EXPECT_EQ(a.violations.joint_limits.truth, 0u);
  EXPECT_EQ(a.violations.joint_limits.output_only, 10u);
  EXPECT_GE(a.violations.any.output_only, 10u);
  // The same in the truth too: counted in both, output-only 0.
  Spec both;
  both.perturb_truth = limit.perturb;
  const EvalReport b = score("limit_both", both);
  EXPECT_EQ(b.violations.joint_limits.output, 10u);
  EXPECT_EQ(b.violations.joint_limits.truth, 10u);
  EXPECT_EQ(b.violations.joint_limits.output_only, 0u);

  // Self-collision: the output's middle finger lies 5 mm from the index (capsules of
  // 7.5 mm radius interpenetrate) in frames [40, 45).
  Spec collide;
  collide.flat_output_tf = true;
  collide.perturb = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>&) {
    if (i < 40 || i >= 45) return;
    for (std::size_t l = 0; l < hand_->tree.links().size(); ++l) {
      const std::string& name = hand_->tree.links()[l].name;
      if (name.rfind("middle_", 0) != 0) continue;
      const int other = hand_->tree.linkIndex("index_" + name.substr(7));
      if (other >= 0) {
        p[l].translation() =
            p[static_cast<std::size_t>(other)].translation() + Eigen::Vector3d(0.0, 0.0, 0.005);
      }
    }
  };
  const EvalReport self = score("self_truth", Spec{});
  const EvalReport c = score("collide", collide);
  EXPECT_GE(c.violations.self_collision.output, 5u);
  EXPECT_EQ(c.violations.self_collision.truth, self.violations.self_collision.truth);
  EXPECT_EQ(c.violations.self_collision.output_only, 5u);
  EXPECT_LT(c.violations.min_capsule_gap_output, -0.009);
}

TEST_F(Eval, FingertipErrorAtTheEndOfAnOcclusionGap) {
  // The index tip marker hidden in frames [60, 100): the output's index tip 30 mm off on
  // the gap's last frame (99) only, 1 mm elsewhere in the gap.
  const int tip = hand_->tree.requireLink("index_tip");
  Spec gap;
  gap.flat_output_tf = true;
  gap.perturb_markers = [&](int i, hand_ik_msgs::MarkerArray& ma) {
    if (i < 60 || i >= 100) return;
    for (auto& mk : ma.markers) {
      if (mk.label.find("index_tip") == std::string::npos) continue;
      mk.occluded = true;
      mk.position.x = mk.position.y = mk.position.z = std::nan("");
    }
  };
  gap.perturb = [&](int i, std::vector<Eigen::Isometry3d>& p, std::vector<double>&) {
    if (i >= 60 && i < 100) {
      p[static_cast<std::size_t>(tip)].translation() +=
          Eigen::Vector3d(i == 99 ? 0.03 : 0.001, 0.0, 0.0);
    }
  };
  const EvalReport r = score("gap", gap);
  EXPECT_EQ(r.rows[kIndex].gaps, 1u);
  EXPECT_EQ(r.rows[kOverallRow].gaps, 1u);
  EXPECT_NEAR(r.rows[kIndex].gap_end_error.maxOrNaN(), 0.03, 1e-9);
  for (int f = 0; f < 5; ++f) {
    if (f != kIndex) {
      EXPECT_EQ(r.rows[f].gaps, 0u) << f;
    }
  }
  // A shorter gap than gap_min_frames is not one.
  EvalOptions strict;
  strict.gap_min_frames = 41;
  EXPECT_EQ(score("gap41", gap, strict).rows[kIndex].gaps, 0u);
}

// A glove whose middle markers slide (6 mm/rad along the bone, 8 dorsal), simulated with
// 0.5 mm noise per axis. hand_ik_eval reads the slide from the URDF: the truth scored
// against itself has each *_middle residual at the noise (0.87 mm RMS), and the output of
// the tracker run with the same subject (and the simulator's noise model, as
// hand_ik_bench_accuracy's simulated scenarios) within the 2 mm goal (0.7-1.6 mm). Scored
// with the same URDF without the element, both are the rigid marker's, 3-5 mm.
TEST(EvalSkinSlide, MiddleResidualOfASlidingGloveIsTheSlidMarkers) {
  const fs::path dir = fs::path(::testing::TempDir()) / "hand_ik_eval_test_slide";
  fs::create_directories(dir);
  hand_ik::hand::HandDimensions dims = hand_ik::hand::anthropometricDimensions();
  for (auto& f : dims.finger) f.middle_marker_slide = Eigen::Vector3d(0.006, 0.0, 0.008);
  const std::string slid_xml = hand_ik::hand::makeHandUrdf(dims, hand_ik::hand::Side::kRight);
  std::string rigid_xml;
  std::istringstream lines(slid_xml);
  int removed = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.find("<hand_ik_skin_slide") != std::string::npos) {
      ++removed;
    } else {
      rigid_xml += line + "\n";
    }
  }
  ASSERT_EQ(removed, 5);
  const std::string slid = (dir / "slid.urdf").string();
  const std::string rigid = (dir / "rigid.urdf").string();
  std::ofstream(slid) << slid_xml;
  std::ofstream(rigid) << rigid_xml;

  hand_ik::tools::SimOptions o;
  o.urdf = slid;
  o.marker_map = kMarkers;
  o.motions = hand_ik::tools::parseMotions("fist,pinch");
  o.duration = 8.0;
  o.rate = 100.0;
  o.noise_sigma = 0.0005;
  o.seed = 3;
  const std::string input = (dir / "input.bag").string();
  (void)hand_ik::tools::simulateToBag(o, input);
  const EvalHand slid_hand = hand_ik::tools::loadEvalHand(slid, kMarkers);
  const EvalHand rigid_hand = hand_ik::tools::loadEvalHand(rigid, kMarkers);

  // The truth against itself.
  EvalOptions truth;
  truth.joint_states_topic = "/ground_truth/joint_states";
  truth.tf_topic = "/ground_truth/tf";
  const EvalReport truth_slid = hand_ik::tools::evaluateBag(input, slid_hand, truth);
  const EvalReport truth_rigid = hand_ik::tools::evaluateBag(input, rigid_hand, truth);

  // The tracker's output.
  hand_ik::tools::AccuracyScenario s;
  s.name = "slid";
  s.input_bag = input;
  s.recording_urdf = slid;
  s.recording_markers = kMarkers;
  hand_ik::hand::TrackerParams params;
  params.solver.marker_noise = o.noise_sigma;
  params.solver.bone_marker_noise = o.noise_sigma;
  const hand_ik::tools::AccuracyResult tracked =
      hand_ik::tools::runScenario(s, params, dir.string(), true);
  ASSERT_TRUE(tracked.bone_markers_used);
  const EvalReport tracked_rigid =
      hand_ik::tools::evaluateBag((dir / "slid" / "scored.bag").string(), rigid_hand, {});

  for (const EvalReport* r : {&truth_slid, &truth_rigid, &tracked.report, &tracked_rigid})
    ASSERT_EQ(r->markers.size(), 5U);
  for (std::size_t m = 0; m < 5; ++m) {
    const auto& label = truth_slid.markers[m].label;
    const double ts = truth_slid.markers[m].residual.rms();
    const double tr = truth_rigid.markers[m].residual.rms();
    const double ks = tracked.report.markers[m].residual.rms();
    const double kr = tracked_rigid.markers[m].residual.rms();
    std::cout << label << ": residual RMS truth " << ts * 1e3 << " mm with its slide, " << tr * 1e3
              << " mm rigid; tracked " << ks * 1e3 << " mm with its slide, " << kr * 1e3
              << " mm rigid\n";
    EXPECT_EQ(tracked.report.markers[m].label, label);
    EXPECT_GT(truth_slid.markers[m].residual.count, 700U);
    EXPECT_EQ(tracked.report.markers[m].residual.count, truth_slid.markers[m].residual.count);
    const double noise = std::sqrt(3.0) * o.noise_sigma;
    EXPECT_NEAR(ts, noise, 0.1 * noise) << label;
    EXPECT_GT(tr, ts + 0.002) << label;
    EXPECT_LT(ks, 0.002) << label;  // the *_middle goal (docs/benchmarks.md)
    EXPECT_GT(kr, ks + 0.002) << label;
  }
  fs::remove_all(dir);
}

}  // namespace
