// The calibration's goals (docs/hand_model.md, "Subject calibration"): simulated subjects of
// other sizes with every marker misplaced by up to 3 mm, calibrated on the protocol's motion
// (hand_ik_sim --motion calibration) and tracked on natural grasps; and the real recording,
// calibrated on one half and checked on the other. Each test asserts the goal's figure.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "../tools/real_recording.hpp"
#include "common/sim.hpp"
#include "common/urdf_tree.hpp"
#include "hand_ik/hand/calibration.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "hand_ik/io/mocap_file.hpp"
#include "tracker_recording.hpp"

namespace hand_ik::hand::test {
namespace {

constexpr double kOffsetNoise = 0.003;  // m, each marker's placement error (uniform per axis)
constexpr double kRmseGoal = 0.0003;    // m, calibrated minus true-URDF joint-centre RMSE
constexpr double kBoneGoal = 0.0015;    // m
constexpr double kRestGoal = 0.05;      // rad
constexpr double kTipFractionGoal = 0.995;

/// The subject: the anthropometric hand of length L, every marker moved by a fixed random
/// offset (the glove or skin placement the nominal map does not know).
HandDimensions subject(double length, std::uint64_t seed) {
  HandDimensions d = anthropometricDimensions(length, kDefaultHandBreadth * length / 0.19);
  std::mt19937_64 rng(seed);
  auto jitter = [&]() {
    Eigen::Vector3d v;
    for (int a = 0; a < 3; ++a) v[a] = kOffsetNoise * (2.0 * tools::uniform01(rng) - 1.0);
    return v;
  };
  for (auto& f : d.finger) {
    f.tip_marker += jitter();
    f.middle_marker += jitter();
  }
  for (auto* set : {&d.seed_palm_marker, &d.glove_palm_marker})
    for (Eigen::Vector3d& p : *set) p += jitter();
  return d;
}

/// Frames of `motions` on the subject URDF (100 Hz, 0.5 mm noise), by `model`'s markers, and
/// the true joint centres per frame (hand root, then per finger MCP, PIP, DIP, tip).
struct Simulated {
  CalibrationInput input;
  std::vector<std::vector<Eigen::Vector3d>> centres;
};

Simulated simulate(const std::string& urdf_path, const std::string& map_path,
                   const HandModel& model, const std::string& motions, double duration,
                   std::uint64_t seed) {
  tools::SimOptions opt;
  opt.urdf = urdf_path;
  opt.marker_map = map_path;
  opt.motions = tools::parseMotions(motions);
  opt.duration = duration;
  opt.rate = 100.0;
  opt.noise_sigma = 0.0005;
  opt.seed = seed;
  const tools::UrdfTree tree = tools::UrdfTree::fromFile(opt.urdf);
  const tools::HandLayout layout = tools::HandLayout::fromTree(tree);
  const auto markers = tools::loadMarkerMapForTools(opt.marker_map, tree, layout);
  std::mt19937_64 rng(opt.seed);
  const tools::Trajectory trajectory(tree, opt, rng);
  std::vector<int> link_of(static_cast<std::size_t>(model.markerCount()), -1);
  for (const auto& m : markers)
    link_of[static_cast<std::size_t>(model.markerIndex(m.label))] = m.link_index;
  std::vector<int> centre_link{tree.requireLink(model.rootLink())};
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = model.finger(fingerAt(f));
    for (int k = 0; k < 4; ++k)
      centre_link.push_back(
          tree.requireLink(model.linkName(k < 3 ? fm.joint_child_link[k + 1] : fm.tip_link)));
  }
  Simulated out;
  out.input.frame_period = 1.0 / opt.rate;
  const auto frames = static_cast<std::size_t>(std::floor(opt.duration * opt.rate)) + 1;
  std::vector<double> q;
  Eigen::Isometry3d wrist;
  std::vector<Eigen::Isometry3d> poses;
  for (std::size_t i = 0; i < frames; ++i) {
    trajectory.sample(static_cast<double>(i) / opt.rate, q, wrist);
    tree.forwardKinematics(q, wrist, poses);
    std::vector<Eigen::Vector3d> f(static_cast<std::size_t>(model.markerCount()));
    for (int m = 0; m < model.markerCount(); ++m) {
      const Eigen::Vector3d n(tools::standardNormal(rng), tools::standardNormal(rng),
                              tools::standardNormal(rng));
      f[static_cast<std::size_t>(m)] =
          poses[static_cast<std::size_t>(link_of[static_cast<std::size_t>(m)])].translation() +
          opt.noise_sigma * n;
    }
    out.input.frames.push_back(std::move(f));
    std::vector<Eigen::Vector3d> c;
    for (int l : centre_link) c.push_back(poses[static_cast<std::size_t>(l)].translation());
    out.centres.push_back(std::move(c));
  }
  return out;
}

/// Joint-centre RMSE (m) of tracking `frames` (by `nominal`'s markers) with `model`.
double trackRmse(const HandModel& model, const HandModel& nominal, const Simulated& sim) {
  Tracker tracker(model, TrackerParams{});
  double sq = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < sim.input.frames.size(); ++i) {
    MarkerFrame mf;
    mf.stamp = static_cast<double>(i) * sim.input.frame_period;
    for (int m = 0; m < nominal.markerCount(); ++m) {
      const int k = model.markerIndex(nominal.markerLabel(m));
      mf.position[static_cast<std::size_t>(k)] = sim.input.frames[i][static_cast<std::size_t>(m)];
      mf.visible[static_cast<std::size_t>(k)] = true;
    }
    const HandPose& pose = tracker.update(mf);
    const auto& c = sim.centres[i];
    sq += (pose.root.translation() - c[0]).squaredNorm();
    ++n;
    for (int f = 0; f < kFingers; ++f)
      for (int k = 0; k < 4; ++k) {
        sq += (pose.joints[f][k + 1] - c[static_cast<std::size_t>(1 + 4 * f + k)]).squaredNorm();
        ++n;
      }
  }
  return std::sqrt(sq / static_cast<double>(n));
}

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0));
}

class SimulatedSubject : public ::testing::TestWithParam<std::tuple<double, const char*>> {};

TEST_P(SimulatedSubject, CalibratedTrackingMatchesTheTrueHand) {
  const double length = std::get<0>(GetParam());
  const std::string layout = std::get<1>(GetParam());
  const std::string map_path = "config/markers_" + layout + ".yaml";
  const MarkerMap map = loadMarkerMap(map_path);
  const HandDimensions truth_dims = subject(length, static_cast<std::uint64_t>(length * 1e4));
  const std::string truth_urdf = makeHandUrdf(truth_dims, Side::kRight);
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("calib_goal_" + layout + std::to_string(length) + ".urdf"))
                               .string();
  std::ofstream(path) << truth_urdf;
  const HandModel truth = HandModel::fromUrdfString(truth_urdf, map);
  const HandDimensions nominal_dims = anthropometricDimensions();
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);

  const Simulated protocol = simulate(path, map_path, nominal, "calibration", 25.0, 3);
  const Simulated grasps = simulate(path, map_path, nominal, "grasp", 15.0, 4);
  std::filesystem::remove(path);
  const CalibrationResult r = calibrate(nominal, nominal_dims, protocol.input);
  const HandModel fitted = HandModel::fromUrdfString(r.urdf, parseMarkerMap(r.marker_map_yaml));

  const double rmse_true = trackRmse(truth, nominal, grasps);
  const double rmse_fit = trackRmse(fitted, nominal, grasps);
  double worst_bone = 0.0, worst_rest = 0.0;
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& a = fitted.finger(fingerAt(f));
    const FingerModel& b = truth.finger(fingerAt(f));
    for (int k = 0; k < 3; ++k)
      worst_bone = std::max(worst_bone, std::abs(a.bone_length[k] - b.bone_length[k]));
    // Rest offsets: the rest direction and abduction axis against the truth's (which has none).
    worst_rest = std::max(worst_rest, angleBetween(a.joint_position[2] - a.joint_position[1],
                                                   b.joint_position[2] - b.joint_position[1]));
  }
  std::cout << "hand length " << length << " m, " << layout << ": joint-centre RMSE true URDF "
            << rmse_true * 1e3 << " mm, calibrated " << rmse_fit * 1e3 << " mm; worst bone "
            << worst_bone * 1e3 << " mm; worst rest direction " << worst_rest << " rad\n";
  {
    // The optional least-squares fit (step 5), printed for comparison, not asserted.
    CalibrationParams with_fit;
    with_fit.fit_model = true;
    const CalibrationResult rf = calibrate(nominal, nominal_dims, protocol.input, with_fit);
    const HandModel mf = HandModel::fromUrdfString(rf.urdf, parseMarkerMap(rf.marker_map_yaml));
    double bone = 0.0;
    for (int f = 0; f < kFingers; ++f)
      for (int k = 0; k < 3; ++k)
        bone = std::max(bone, std::abs(mf.finger(fingerAt(f)).bone_length[k] -
                                       truth.finger(fingerAt(f)).bone_length[k]));
    int n_fitted = 0;
    for (const auto& p : rf.parameters) n_fitted += p.fitted ? 1 : 0;
    std::cout << "  with the least-squares fit (--fit): joint-centre RMSE "
              << trackRmse(mf, nominal, grasps) * 1e3 << " mm, worst bone " << bone * 1e3 << " mm, "
              << n_fitted << " of " << rf.parameters.size() << " parameters fitted\n";
  }
  EXPECT_LE(rmse_fit - rmse_true, kRmseGoal);
  EXPECT_LE(worst_bone, kBoneGoal);
  EXPECT_LE(worst_rest, kRestGoal);
}

INSTANTIATE_TEST_SUITE_P(Goals, SimulatedSubject,
                         ::testing::Combine(::testing::Values(0.165, 0.185, 0.205),
                                            ::testing::Values("seed", "glove")));

/// Real recording: calibrated on one half, checked on the other, both ways.
TEST(RealRecordingHalves, CalibrationCarriesOverToTheOtherHalf) {
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandDimensions nominal_dims = anthropometricDimensions();
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);
  const auto all = framesFor(nominal, rec, 3000);
  const double period = (rec.frames[2999].time - rec.frames[0].time) / 2999.0;
  std::array<CalibrationInput, 2> half;
  for (int h = 0; h < 2; ++h) {
    half[h].frame_period = period;
    half[h].frames.assign(all.begin() + 1500 * h, all.begin() + 1500 * (h + 1));
  }
  std::array<CalibrationResult, 2> r{calibrate(nominal, nominal_dims, half[0]),
                                     calibrate(nominal, nominal_dims, half[1])};
  double worst_bone = 0.0;
  for (int f = 0; f < kFingers; ++f)
    for (int k = 0; k < 3; ++k)
      worst_bone = std::max(worst_bone, std::abs(r[0].dimensions.finger[f].bone_length[k] -
                                                 r[1].dimensions.finger[f].bone_length[k]));
  std::cout << "bone lengths of the two halves' fits: largest difference " << worst_bone * 1e3
            << " mm\n";
  EXPECT_LE(worst_bone, kBoneGoal);
  for (int h = 0; h < 2; ++h) {
    const HandModel fitted =
        HandModel::fromUrdfString(r[h].urdf, parseMarkerMap(r[h].marker_map_yaml));
    const CalibrationCheck c = checkCalibration(fitted, nominal, half[1 - h], TrackerParams{});
    int clamped = 0;
    for (int f = 0; f < kFingers; ++f)
      for (int j = 0; j < kFingerJoints; ++j) {
        const auto& mine = r[h].dimensions.finger[f];
        const auto& other = r[1 - h].dimensions.finger[f];
        if (other.lower[j] < mine.lower[j] - 1e-3) clamped += c.at_lower[f][j];
        if (other.upper[j] > mine.upper[j] + 1e-3) clamped += c.at_upper[f][j];
      }
    std::cout << "calibrated on half " << h << ", checked on half " << 1 - h
              << ": tip residual <= 1 mm " << 100.0 * c.tipFraction() << " % (per finger";
    for (int f = 0; f < kFingers; ++f)
      std::cout << " " << c.tip_within[f] << "/" << c.tip_visible[f];
    std::cout << "), spurious jumps " << c.spuriousJumps()
              << ", frames clamped at a limit the other half's fit allows " << clamped << "\n";
    EXPECT_GE(c.tipFraction(), kTipFractionGoal) << "half " << h;
    EXPECT_EQ(clamped, 0) << "half " << h;
  }
}

}  // namespace
}  // namespace hand_ik::hand::test
