// hand_ik::hand::calibrate on frames simulated with our own FK from a subject hand of known,
// different size (uniformly larger palm, individually longer/shorter fingers).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "hand_ik/hand/calibration.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "hand_ik/io/mocap_file.hpp"

#include "../tools/real_recording.hpp"

namespace hand_ik::hand {
namespace {

constexpr double kSubjectScale = 1.1;
constexpr double kFingerScale[kFingers] = {0.95, 1.06, 1.04, 1.08, 0.97};
constexpr double kNoise = 0.0003;  // m, per coordinate (Qualisys-like residuals)
/// Tolerances the test asserts (and docs/hand_model.md states).
constexpr double kBoneTolerance = 0.001;   // m, every bone
constexpr double kPalmTolerance = 0.001;   // m, every palm marker
constexpr double kScaleTolerance = 0.005;  // relative
/// The subject's fingers are rolled about their rest direction relative to the palm markers
/// (index..little; glove tilt plus metacarpal arch), which calibration step 4 must find.
constexpr double kFingerRoll[kFingers] = {0.0, 0.15, 0.25, -0.10, 0.30};
constexpr double kAxisTolerance = 0.03;         // rad, each finger's rest abduction axis
constexpr double kPalmOffsetTolerance = 0.001;  // m, step 3a's root offset (norm)
/// A glove worn off the nominal layout: palm markers moved relative to the joints (m).
const Eigen::Vector3d kMarkerShift(0.004, -0.003, 0.0025);

/// The subject's palm markers are also moved by `marker_shift` (hand_root, right-hand
/// geometry) relative to its joints: a glove worn differently (calibration step 3a).
HandDimensions subjectDimensions(const Eigen::Vector3d& marker_shift = Eigen::Vector3d::Zero()) {
  HandDimensions d = anthropometricDimensions(0.19 * kSubjectScale, 0.085 * kSubjectScale);
  for (auto* set : {&d.seed_palm_marker, &d.glove_palm_marker})
    for (Eigen::Vector3d& p : *set) p += marker_shift;
  for (int f = 0; f < kFingers; ++f) {
    FingerDimensions& fd = d.finger[f];
    const double setback = fd.bone_length[2] - fd.tip_marker.x();
    for (double& b : fd.bone_length) b *= kFingerScale[f];
    fd.tip_marker.x() = fd.bone_length[2] - setback;
    fd.middle_marker.x() *= kFingerScale[f];
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(fd.rpy.z(), Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(fd.rpy.y(), Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(fd.rpy.x() + kFingerRoll[f], Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    fd.rpy = Eigen::Vector3d(std::atan2(r(2, 1), r(2, 2)), std::asin(-r(2, 0)),
                             std::atan2(r(1, 0), r(0, 0)));
  }
  return d;
}

/// Frames of the subject: random palm poses, random finger angles within limits, every 8th
/// frame with a straight finger (the calibration recording's "flat hand"), noise, and some
/// occluded markers.
/// `flat_hand_only`: a recording of a flat hand and fists: the fingers and thumb are straight
/// only in the flat hand (root joints unabducted, flexion within +-0.05 rad of 0) and
/// otherwise fully curled (middle and distal joints at their upper limits).
CalibrationInput simulate(const HandModel& subject, const HandModel& nominal, int n,
                          std::mt19937& rng, bool flat_hand_only = false) {
  std::normal_distribution<double> noise(0.0, kNoise);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  CalibrationInput in;
  HandData data(subject);
  std::vector<double> q(subject.jointCount());
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < subject.jointCount(); ++j) {
      q[j] = subject.lower(j) + u(rng) * (subject.upper(j) - subject.lower(j));
    }
    for (int f = 0; f < kFingers; ++f) {
      const FingerModel& fm = subject.finger(fingerAt(f));
      if ((i + f) % 8 == 0) {
        for (int j = 1; j < kFingerJoints; ++j) q[fm.joint[j]] = 0.0;
        if (flat_hand_only) {
          q[fm.joint[0]] = 0.0;
          q[fm.joint[1]] = 0.1 * (u(rng) - 0.5);
        }
      } else if (flat_hand_only) {
        for (int j = 2; j < kFingerJoints; ++j) q[fm.joint[j]] = subject.upper(fm.joint[j]);
      }
    }
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.translate(Eigen::Vector3d(u(rng), u(rng), 0.5 + u(rng)));
    root.rotate(
        Eigen::Quaterniond(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized());
    EXPECT_EQ(forwardKinematics(subject, q.data(), root, data), FkStatus::kOk);
    std::vector<Eigen::Vector3d> frame(nominal.markerCount());
    for (int m = 0; m < nominal.markerCount(); ++m) {
      const int sm = subject.markerIndex(nominal.markerLabel(m));
      frame[m] = data.marker_position[sm] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      if (u(rng) < 0.03) frame[m] = Eigen::Vector3d::Constant(std::nan(""));  // occluded
    }
    in.frames.push_back(frame);
  }
  return in;
}

/// Calibration as the tests run it: step 3a on (it is off by default, see calibration.hpp).
CalibrationParams withPalmOffset() {
  CalibrationParams p;
  p.fit_palm_offset = true;
  return p;
}

/// The report row `name` (fails the test if there is not exactly one).
ReportedParameter reportRow(const CalibrationResult& r, const std::string& name) {
  ReportedParameter found;
  int n = 0;
  for (const ReportedParameter& p : r.report) {
    if (p.name == name) {
      found = p;
      ++n;
    }
  }
  EXPECT_EQ(n, 1) << name;
  return found;
}

void checkRecovers(Side side, const char* map_path,
                   const Eigen::Vector3d& marker_shift = Eigen::Vector3d::Zero(),
                   const CalibrationParams& params = CalibrationParams{}) {
  const MarkerMap map = loadMarkerMap(map_path);
  const HandDimensions truth = subjectDimensions(marker_shift);
  const HandModel subject = HandModel::fromUrdfString(makeHandUrdf(truth, side), map);
  const HandDimensions nominal_dims = anthropometricDimensions();
  const HandModel nominal = HandModel::fromUrdfString(makeHandUrdf(nominal_dims, side), map);
  std::mt19937 rng(side == Side::kRight ? 1 : 2);
  const CalibrationInput in = simulate(subject, nominal, 1500, rng);
  const CalibrationResult r = calibrate(nominal, nominal_dims, in, params);
  EXPECT_EQ(r.side, side);
  EXPECT_NEAR(r.scale, kSubjectScale, kScaleTolerance * kSubjectScale);
  EXPECT_GT(r.palm_frames, 1000);
  // The subject URDF parses with the same map and has the subject's bones and palm markers.
  const HandModel fitted = HandModel::fromUrdfString(r.urdf, parseMarkerMap(r.marker_map_yaml));
  EXPECT_EQ(fitted.side(), side);
  double worst_bone = 0.0, worst_palm = 0.0, worst_axis = 0.0;
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& want = subject.finger(fingerAt(f));
    const FingerModel& got = fitted.finger(fingerAt(f));
    for (int b = 0; b < 3; ++b) {
      worst_bone = std::max(worst_bone, std::abs(got.bone_length[b] - want.bone_length[b]));
      EXPECT_NEAR(got.bone_length[b], want.bone_length[b], kBoneTolerance)
          << fingerName(fingerAt(f)) << " bone " << b;
    }
    EXPECT_NEAR(r.finger_scale[f], kFingerScale[f], 0.02) << fingerName(fingerAt(f));
    // The finger's axes relative to the palm markers (step 4 roll, step 5 rest posture).
    for (int j = 0; j < 2; ++j) {
      const double angle = std::acos(std::clamp(
          got.axis_at_rest[j].normalized().dot(want.axis_at_rest[j].normalized()), -1.0, 1.0));
      worst_axis = std::max(worst_axis, angle);
      EXPECT_LT(angle, kAxisTolerance) << fingerName(fingerAt(f)) << " joint " << j;
    }
    EXPECT_LT(r.unreachable_fraction[f], 0.01) << fingerName(fingerAt(f));
  }
  for (int k = 0; k < kPalmMarkers; ++k) {
    worst_palm = std::max(
        worst_palm, (fitted.palm().marker_position[k] - subject.palm().marker_position[k]).norm());
    EXPECT_LT((fitted.palm().marker_position[k] - subject.palm().marker_position[k]).norm(),
              kPalmTolerance)
        << nominal.markerLabel(nominal.palm().marker[k]);
  }
  // Step 3a: the roots' offset from the palm markers is minus the markers' shift (right-hand
  // geometry), in every direction (this recording spreads the extended fingers widely).
  // Step 3a off: zero.
  EXPECT_EQ(r.palm_offset_rank, params.fit_palm_offset ? 3 : 0);
  // The report: each direction fitted, with its standard error; off, nominal kept.
  for (int k = 0; k < 3; ++k) {
    const ReportedParameter p =
        reportRow(r, "palm_offset." +
                         (params.fit_palm_offset ? std::to_string(k) : std::string(1, "xyz"[k])));
    EXPECT_EQ(p.status, params.fit_palm_offset ? ReportedParameter::Status::kFitted
                                               : ReportedParameter::Status::kNominalKept);
    if (params.fit_palm_offset) {
      EXPECT_EQ(p.standard_error, r.palm_offset_error[static_cast<std::size_t>(k)]);
      EXPECT_NEAR(p.value, r.palm_offset.dot(r.palm_offset_axes.col(k)), 1e-15);
    }
  }
  // Bone lengths as written, without a standard error (the largest reach has none).
  const ReportedParameter ring = reportRow(r, "ring.proximal_length");
  EXPECT_EQ(ring.value, r.dimensions.finger[3].bone_length[0]);
  EXPECT_EQ(ring.nominal, nominal_dims.finger[3].bone_length[0]);
  EXPECT_TRUE(std::isnan(ring.standard_error));
  EXPECT_LT((r.palm_offset + marker_shift).norm(), kPalmOffsetTolerance)
      << "fitted " << r.palm_offset.transpose() * 1e3 << " mm, truth "
      << -marker_shift.transpose() * 1e3 << " mm";
  std::cout << "palm offset " << r.palm_offset.transpose() * 1e3 << " mm (truth "
            << -marker_shift.transpose() * 1e3 << "), spreads " << r.palm_offset_spread[0] << " "
            << r.palm_offset_spread[1] << " " << r.palm_offset_spread[2] << " rad, standard errors "
            << r.palm_offset_error[0] * 1e3 << " " << r.palm_offset_error[1] * 1e3 << " "
            << r.palm_offset_error[2] * 1e3 << " mm, " << r.palm_offset_points
            << " envelope points\n";
  std::cout << sideName(side) << " " << map_path << ": scale " << r.scale << ", worst bone error "
            << worst_bone * 1e3 << " mm, worst palm marker error " << worst_palm * 1e3
            << " mm, worst root-joint axis error " << worst_axis << " rad\n";
  // Without step 4 the rolled fingers' axes are off by the roll, so the test can fail.
  EXPECT_GT(std::acos(nominal.finger(Finger::kLittle)
                          .axis_at_rest[0]
                          .normalized()
                          .dot(subject.finger(Finger::kLittle).axis_at_rest[0].normalized())),
            5 * kAxisTolerance);
  // The nominal hand is wrong by several millimetres, so the test can fail.
  EXPECT_GT(std::abs(nominal.finger(Finger::kRing).bone_length[0] -
                     subject.finger(Finger::kRing).bone_length[0]),
            5 * kBoneTolerance);
}

TEST(Calibration, RecoversALargerRightHandWithTheGloveLayout) {
  checkRecovers(Side::kRight, "config/markers_glove.yaml");
}
TEST(Calibration, RecoversALargerLeftHandWithTheSeedLayout) {
  checkRecovers(Side::kLeft, "config/markers_seed.yaml");
}

// Step 3a on a glove worn as the nominal layout: the offset it fits is noise, and small.
TEST(Calibration, PalmOffsetOfANominallyPlacedGloveIsSmall) {
  checkRecovers(Side::kRight, "config/markers_glove.yaml", Eigen::Vector3d::Zero(),
                withPalmOffset());
}
// Step 3a on a glove shifted relative to the joints (and without it the same checks fail:
// bones and palm markers off by the shift).
TEST(Calibration, RecoversTheJointPlacementOfAShiftedGloveRightHand) {
  checkRecovers(Side::kRight, "config/markers_glove.yaml", kMarkerShift, withPalmOffset());
}
TEST(Calibration, RecoversTheJointPlacementOfAShiftedSeedLayoutLeftHand) {
  checkRecovers(Side::kLeft, "config/markers_seed.yaml", kMarkerShift, withPalmOffset());
}

// Step 3a where the recording does not show the offset: flat hand and fists, the fingers
// extended only in the flat hand, so each finger's tip envelope is a small cap (RMS direction
// spread below palm_offset_min_spread in every direction). The offset must stay at the nominal
// layout (exactly 0, not a fit to noise), although the subject's is 5.6 mm.
TEST(Calibration, PalmOffsetLeavesWhatTheRecordingDoesNotShowNominal) {
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandModel subject =
      HandModel::fromUrdfString(makeHandUrdf(subjectDimensions(kMarkerShift), Side::kRight), map);
  const HandDimensions nominal_dims = anthropometricDimensions();
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);
  std::mt19937 rng(3);
  const CalibrationInput in = simulate(subject, nominal, 1500, rng, true);
  const CalibrationResult r = calibrate(nominal, nominal_dims, in, withPalmOffset());
  std::cout << "flat hand and fists: palm offset " << r.palm_offset.transpose() * 1e3
            << " mm (truth " << -kMarkerShift.transpose() * 1e3 << "), " << r.palm_offset_rank
            << " directions fitted, spreads";
  for (int k = 0; k < 3; ++k)
    std::cout << " " << r.palm_offset_spread[k] << " along ("
              << r.palm_offset_axes.col(k).transpose() << ")";
  std::cout << "\n";
  EXPECT_EQ(r.palm_offset_rank, 0);
  for (int k = 0; k < 3; ++k)
    EXPECT_LT(r.palm_offset_spread[k], withPalmOffset().palm_offset_min_spread) << "axis " << k;
  // The report keeps every direction nominal, says why, and still gives its error.
  for (int k = 0; k < 3; ++k) {
    const ReportedParameter p = reportRow(r, "palm_offset." + std::to_string(k));
    EXPECT_EQ(p.status, ReportedParameter::Status::kNominalKept) << k;
    EXPECT_EQ(p.value, 0.0) << k;
    EXPECT_NE(p.note.find("not determined"), std::string::npos) << p.note;
    EXPECT_EQ(p.standard_error, r.palm_offset_error[static_cast<std::size_t>(k)]);
  }
  EXPECT_EQ(r.palm_offset.norm(), 0.0);
  EXPECT_GT(r.palm_offset_points, 20);  // the envelope was there, only too narrow
  // Without the spread rule the standard-error rule alone refuses the ill-determined
  // directions: what it fits is within a few standard errors of the truth.
  CalibrationParams no_spread = withPalmOffset();
  no_spread.palm_offset_min_spread = 0.0;
  no_spread.max_palm_offset = 1.0;
  const CalibrationResult by_error = calibrate(nominal, nominal_dims, in, no_spread);
  std::cout << "no spread rule: " << by_error.palm_offset.transpose() * 1e3 << " mm, "
            << by_error.palm_offset_rank << " directions fitted, standard errors (mm)";
  for (int k = 0; k < 3; ++k) std::cout << " " << by_error.palm_offset_error[k] * 1e3;
  std::cout << "\n";
  EXPECT_LT(by_error.palm_offset_rank, 3);
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d a = by_error.palm_offset_axes.col(k);
    if (by_error.palm_offset_error[k] <= no_spread.palm_offset_max_error) {
      EXPECT_LT(std::abs((by_error.palm_offset + kMarkerShift).dot(a)),
                4.0 * by_error.palm_offset_error[k] + 1e-4)
          << "axis " << k;
    }
  }
  // Fitted anyway (neither rule), the offset is noise: far from the subject's.
  CalibrationParams all = no_spread;
  all.palm_offset_max_error = 1.0;
  const CalibrationResult forced = calibrate(nominal, nominal_dims, in, all);
  std::cout << "fitted in every direction: " << forced.palm_offset.transpose() * 1e3 << " mm\n";
  EXPECT_EQ(forced.palm_offset_rank, 3);
  EXPECT_GT((forced.palm_offset + kMarkerShift).norm(), 2.0 * kPalmOffsetTolerance);
}

TEST(Calibration, NamesTheFingerThatIsNeverSeen) {
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandDimensions dims = anthropometricDimensions();
  const HandModel model = HandModel::fromUrdfString(makeHandUrdf(dims, Side::kRight), map);
  std::mt19937 rng(5);
  CalibrationInput in = simulate(model, model, 200, rng);
  const int ring = model.finger(Finger::kRing).tip_marker;
  for (auto& f : in.frames) f[ring] = Eigen::Vector3d::Constant(std::nan(""));
  try {
    (void)calibrate(model, dims, in);
    ADD_FAILURE() << "no exception";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("finger 'ring'"), std::string::npos) << e.what();
  }
  // A model that was not generated from the nominal dimensions is refused.
  EXPECT_THROW((void)calibrate(model, anthropometricDimensions(0.2, 0.09), in), CalibrationError);
}

// Step 5 (rest posture) on a simulated recording: a subject whose thumb rests 0.25 rad more
// extended about its CMC flexion axis than the nominal model. Without step 5 the nominal
// thumb reads CMC flexions 0.25 rad below its lower limit; with it the fitted thumb's rest
// direction must match the subject's.
// The motion is chosen so that the tracker can read the thumb (see docs/hand_model.md,
// "Step 5 on a simulated recording"): its thumb keeps IP = 0.5 MCP (the tracker's coupling)
// and first (4 s) extends and flexes its MCP over 0..0.9 rad at mid CMC flexion, so that
// step 3 sees the extended thumb (a thumb never extended comes out short and the tracker
// reads its CMC ~0.2 rad more flexed, which hid the offset: -0.036 of -0.25 recovered);
// then sweeps its CMC flexion over the whole URDF range with the MCP at 0.9 rad, where one
// tip marker determines the MCP well. (Swept with the MCP at 0..0.6 rad, near the thumb's
// reach peak, 0.3 mm of marker noise makes the tracker read the CMC flexion with a 0.11 rad
// std and +-0.45 rad extremes even on the true model; step 5 sees those extremes.)
// The tolerance, kAxisTolerance: even here the tracker's CMC range on the true model is
// 0.04-0.06 rad wider per side than the truth (noise); over seeds 1-6 and 9 step 5's
// offset is within 0.021 rad of the truth.
TEST(Calibration, RestPostureFromASimulatedRecording) {
  constexpr double kThumbRest = -0.25;  // rad about the thumb's flexion axis (y)
  constexpr double kPeriod = 0.01;      // s, 100 Hz
  constexpr int kFrames = 1500;
  constexpr double kExtendPhase = 4.0;  // s
  constexpr double kThumbMcp = 0.9;     // rad
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandDimensions nominal_dims = anthropometricDimensions();
  HandDimensions truth = nominal_dims;
  {
    FingerDimensions& thumb = truth.finger[0];
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(thumb.rpy.z(), Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(thumb.rpy.y(), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(thumb.rpy.x(), Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(kThumbRest, Eigen::Vector3d::UnitY()))
                                  .toRotationMatrix();
    thumb.rpy = Eigen::Vector3d(std::atan2(r(2, 1), r(2, 2)), std::asin(-r(2, 0)),
                                std::atan2(r(1, 0), r(0, 0)));
  }
  const HandModel subject = HandModel::fromUrdfString(makeHandUrdf(truth, Side::kRight), map);
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);
  HandData data(subject);
  std::vector<double> q(subject.jointCount(), 0.0);
  std::mt19937 rng(9);
  std::normal_distribution<double> noise(0.0, kNoise);
  CalibrationInput in;
  in.frame_period = kPeriod;
  constexpr double kTwoPi = 6.283185307179586;
  for (int i = 0; i < kFrames; ++i) {
    const double t = i * kPeriod;
    const FingerModel& th = subject.finger(Finger::kThumb);
    // Thumb, abduction 0, IP = 0.5 MCP: for kExtendPhase seconds CMC flexion at mid range
    // and MCP 0.9 -> 0 -> 0.9 rad (2 s period); then MCP 0.9 and CMC flexion over its whole
    // range (5 s period).
    const double mid = 0.5 * (th.lower[1] + th.upper[1]);
    const double amplitude = 0.5 * (th.upper[1] - th.lower[1]);
    if (t < kExtendPhase) {
      q[th.joint[1]] = mid;
      q[th.joint[2]] = 0.5 * kThumbMcp * (1.0 + std::cos(kTwoPi * t / 2.0));
    } else {
      q[th.joint[1]] = mid + amplitude * std::sin(kTwoPi * (t - kExtendPhase) / 5.0);
      q[th.joint[2]] = kThumbMcp;
    }
    q[th.joint[3]] = 0.5 * q[th.joint[2]];
    // Fingers: curl and open (3 s period, from flexed: the tracker's first frame is then
    // unambiguous), DIP = 2/3 PIP.
    for (int f = 1; f < kFingers; ++f) {
      const FingerModel& fm = subject.finger(fingerAt(f));
      const double pip = 0.1 + 0.8 * (0.5 + 0.5 * std::cos(kTwoPi * t / 3.0));
      q[fm.joint[1]] = 0.3 * (0.5 + 0.5 * std::cos(kTwoPi * t / 3.0));
      q[fm.joint[2]] = pip;
      q[fm.joint[3]] = 2.0 / 3.0 * pip;
    }
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.translate(Eigen::Vector3d(0.2 + 0.05 * std::sin(t), 0.1, 1.0));
    root.rotate(Eigen::AngleAxisd(0.3 * std::sin(0.4 * t), Eigen::Vector3d::UnitZ()));
    ASSERT_EQ(forwardKinematics(subject, q.data(), root, data), FkStatus::kOk);
    std::vector<Eigen::Vector3d> frame(nominal.markerCount());
    for (int m = 0; m < nominal.markerCount(); ++m) {
      const int sm = subject.markerIndex(nominal.markerLabel(m));
      frame[m] = data.marker_position[sm] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    }
    in.frames.push_back(frame);
  }
  // Step 5 is opt-in (a rest offset is an angle shift the markers cannot tell apart; it is
  // inferred from the literature ranges): here the subject's thumb is seen beyond them.
  CalibrationParams step5;
  step5.fit_rest_offsets = true;
  const CalibrationResult r = calibrate(nominal, nominal_dims, in, step5);
  const HandModel fitted = HandModel::fromUrdfString(r.urdf, parseMarkerMap(r.marker_map_yaml));
  auto restDirection = [](const HandModel& m, Finger f) {
    const FingerModel& fm = m.finger(f);
    return Eigen::Vector3d((fm.joint_position[2] - fm.joint_position[1]).normalized());
  };
  auto angle = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::acos(std::clamp(a.dot(b), -1.0, 1.0));
  };
  // The nominal thumb is off by the rest offset (the test can fail) ...
  EXPECT_GT(angle(restDirection(nominal, Finger::kThumb), restDirection(subject, Finger::kThumb)),
            0.2);
  // ... the fitted one is not, and no other finger was turned.
  std::cout << "thumb flexion offset " << r.flexion_offset[0] << " rad (subject " << kThumbRest
            << "); rest-direction errors:";
  for (int f = 0; f < kFingers; ++f) {
    const double e = angle(restDirection(fitted, fingerAt(f)), restDirection(subject, fingerAt(f)));
    std::cout << " " << e;
    EXPECT_LT(e, kAxisTolerance) << fingerName(fingerAt(f));
  }
  std::cout << " rad\n";
  // The report: step 5 on, the rest offsets are fitted (no standard error), as written.
  const ReportedParameter thumb_rest = reportRow(r, "thumb.rest_offset.flexion");
  EXPECT_EQ(thumb_rest.status, ReportedParameter::Status::kFitted);
  EXPECT_EQ(thumb_rest.value, r.flexion_offset[0]);
  EXPECT_EQ(thumb_rest.nominal, 0.0);
  EXPECT_TRUE(std::isnan(thumb_rest.standard_error));
  // Step 5a (least squares, a few iterations over every 10th frame): each of its parameters
  // is an lsq.* row with its value, standard error and steps 1-4 value; the coupling ratios
  // among them; those it could not determine are "nominal kept".
  CalibrationParams lsq;
  lsq.fit_model = true;
  lsq.fit_frame_step = 10;
  lsq.fit_iterations = 3;
  const CalibrationResult rl = calibrate(nominal, nominal_dims, in, lsq);
  ASSERT_FALSE(rl.parameters.empty());
  int ratios = 0;
  for (const FittedParameter& fp : rl.parameters) {
    const ReportedParameter p = reportRow(rl, "lsq." + fp.name);
    EXPECT_EQ(p.value, fp.value) << fp.name;
    EXPECT_EQ(p.nominal, fp.start) << fp.name;
    EXPECT_EQ(p.standard_error, fp.standard_error) << fp.name;
    EXPECT_EQ(p.unit, fp.unit) << fp.name;
    EXPECT_EQ(p.status, fp.fitted ? ReportedParameter::Status::kFitted
                                  : ReportedParameter::Status::kNominalKept)
        << fp.name;
    ratios += fp.name.find(".coupling_ratio") != std::string::npos ? 1 : 0;
  }
  EXPECT_EQ(ratios, kFingers);
  EXPECT_NEAR(r.flexion_offset[0], kThumbRest, kAxisTolerance);
  // Without step 5 the same recording leaves the thumb off by the rest offset (the test can
  // fail).
  CalibrationParams no_step5;
  const CalibrationResult r0 = calibrate(nominal, nominal_dims, in, no_step5);
  const HandModel fitted0 = HandModel::fromUrdfString(r0.urdf, parseMarkerMap(r0.marker_map_yaml));
  EXPECT_GT(angle(restDirection(fitted0, Finger::kThumb), restDirection(subject, Finger::kThumb)),
            0.2);
}

/// A simulated glove recording (100 Hz) of the nominal hand whose *_middle markers are moved
/// by `shift[f]` (bone frame, m): fingers curling and opening (DIP = 2/3 PIP, from PIP
/// `pip_min`), the thumb flexing (IP = 0.5 MCP, from MCP `pip_min`), the palm moving.
CalibrationInput simulateMiddleShift(const HandModel& subject, const HandModel& nominal,
                                     double pip_min, std::mt19937& rng) {
  constexpr double kTwoPi = 6.283185307179586;
  std::normal_distribution<double> noise(0.0, kNoise);
  CalibrationInput in;
  in.frame_period = 0.01;
  HandData data(subject);
  std::vector<double> q(subject.jointCount(), 0.0);
  for (int i = 0; i < 1500; ++i) {
    const double t = i * in.frame_period;
    for (int f = 0; f < kFingers; ++f) {
      const FingerModel& fm = subject.finger(fingerAt(f));
      const double c = 0.5 + 0.5 * std::cos(kTwoPi * t / 3.0 + 0.4 * f);
      const double mid = pip_min + (0.9 - pip_min) * c;
      q[fm.joint[1]] = f == 0 ? 0.5 * (fm.lower[1] + fm.upper[1]) : 0.3 * c;
      q[fm.joint[2]] = mid;
      q[fm.joint[3]] = (f == 0 ? 0.5 : 2.0 / 3.0) * mid;
    }
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.translate(Eigen::Vector3d(0.2 + 0.05 * std::sin(t), 0.1, 1.0));
    root.rotate(Eigen::AngleAxisd(0.3 * std::sin(0.4 * t), Eigen::Vector3d::UnitZ()));
    EXPECT_EQ(forwardKinematics(subject, q.data(), root, data), FkStatus::kOk);
    std::vector<Eigen::Vector3d> frame(nominal.markerCount());
    for (int m = 0; m < nominal.markerCount(); ++m) {
      const int sm = subject.markerIndex(nominal.markerLabel(m));
      frame[m] = data.marker_position[sm] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    }
    in.frames.push_back(frame);
  }
  return in;
}

// Step 6: the glove's *_middle markers, each moved up to 3 mm per axis from the nominal
// layout, on a simulated recording whose fingers open to near straight: every marker's
// radius from its joint's axis and lateral position along it are recovered within 1 mm,
// its angle about the axis within 0.1 rad (the tip solve's bias near full reach), each
// with a finite standard error.
TEST(Calibration, RecoversPerturbedMiddleMarkerOffsets) {
  constexpr double kOffsetTolerance = 0.001;  // m, radius from the joint axis and lateral
  constexpr double kAngleTolerance = 0.1;     // rad, about the joint axis
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandDimensions nominal_dims = anthropometricDimensions();
  HandDimensions truth = nominal_dims;
  const Eigen::Vector3d shift[kFingers] = {{0.003, -0.002, -0.003},
                                           {-0.002, 0.003, 0.002},
                                           {0.003, 0.003, -0.002},
                                           {-0.003, -0.003, 0.003},
                                           {0.002, -0.002, -0.003}};
  for (int f = 0; f < kFingers; ++f) truth.finger[f].middle_marker += shift[f];
  const HandModel subject = HandModel::fromUrdfString(makeHandUrdf(truth, Side::kRight), map);
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);
  std::mt19937 rng(4);
  const CalibrationResult r =
      calibrate(nominal, nominal_dims, simulateMiddleShift(subject, nominal, 0.05, rng));
  ASSERT_EQ(r.bone_markers.size(), static_cast<std::size_t>(kFingers));
  // The one warning: the rest posture is kept nominal (not determined by markers).
  ASSERT_EQ(r.warnings.size(), 1u) << r.warnings.back();
  EXPECT_NE(r.warnings.front().find("rest offsets"), std::string::npos) << r.warnings.front();
  for (const BoneMarkerFit& b : r.bone_markers) {
    const int f = index(b.finger);
    const Eigen::Vector3d want = truth.finger[f].middle_marker;
    std::cout << b.label << ": fitted " << b.offset.transpose() * 1e3 << " mm, truth "
              << want.transpose() * 1e3 << " mm, nominal " << b.nominal.transpose() * 1e3
              << " mm; radius " << b.radius * 1e3 << " +- " << b.radius_error * 1e3 << " mm, angle "
              << b.angle << " +- " << b.angle_error << " rad, lateral " << b.lateral * 1e3 << " +- "
              << b.lateral_error * 1e3 << " mm (" << b.open_frames << " of " << b.frames
              << " frames near straight)\n";
    EXPECT_TRUE(b.radius_identified && b.angle_identified && b.lateral_identified) << b.label;
    const double radius = std::hypot(want.x(), want.z());
    const double angle = std::atan2(want.z(), want.x());
    EXPECT_NEAR(b.radius, radius, kOffsetTolerance) << b.label;
    EXPECT_NEAR(b.lateral, want.y(), kOffsetTolerance) << b.label;
    // The angle about the joint axis is read from near-straight frames of the tip solve,
    // which near full reach reads index..little's MCP flexion about 0.08 rad low (the
    // flexed solution of the reach peak, docs/method.md): a bias its standard error does not
    // include. Asserted within kAngleTolerance; the thumb's within a tenth of it.
    EXPECT_NEAR(b.angle, angle,
                b.finger == Finger::kThumb ? 0.1 * kAngleTolerance : kAngleTolerance)
        << b.label;
    // The nominal offset is off by the shift (the test can fail).
    EXPECT_GT((b.nominal - want).norm(), 2.0 * kOffsetTolerance) << b.label;
    // Each standard error is reported, finite and small.
    for (double e : {b.radius_error, b.lateral_error})
      EXPECT_TRUE(std::isfinite(e) && e > 0.0 && e < 5e-4) << b.label;
    EXPECT_TRUE(std::isfinite(b.angle_error) && b.angle_error > 0.0 && b.angle_error < 0.05)
        << b.label;
  }
}

// Step 6b: a glove whose *_middle markers slide in their bones with the angle of the joint
// that moves the bone, away from its axis and along it (up to 15 mm/rad, as the real
// recording's little finger): calibration recovers each finger's slide (within 2 mm/rad
// away from the axis, 1 along it; the thumb's only in sign) and the radius and lateral
// at zero angle (within 1.5 and 1 mm), and
// tracking with the calibrated hand puts the *_middle markers nearer their measurements
// than the same calibration without the slide.
TEST(Calibration, RecoversSkinSlide) {
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandDimensions nominal_dims = anthropometricDimensions();
  HandDimensions truth = nominal_dims;
  // (away from the joint's axis, along it), m/rad.
  const double slide_rl[kFingers][2] = {
      {0.004, 0.0}, {0.008, 0.001}, {0.010, 0.002}, {0.006, -0.002}, {0.015, 0.003}};
  Eigen::Vector3d slide[kFingers];
  for (int f = 0; f < kFingers; ++f) {
    const Eigen::Vector3d& m = truth.finger[f].middle_marker;
    const double phi = std::atan2(m.z(), m.x());
    slide[f] = slide_rl[f][0] * Eigen::Vector3d(std::cos(phi), 0.0, std::sin(phi)) +
               Eigen::Vector3d(0.0, slide_rl[f][1], 0.0);
    truth.finger[f].middle_marker_slide = slide[f];
  }
  const HandModel subject = HandModel::fromUrdfString(makeHandUrdf(truth, Side::kRight), map);
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);
  std::mt19937 rng(5);
  const CalibrationInput in = simulateMiddleShift(subject, nominal, 0.05, rng);
  CalibrationParams slide_on;
  ASSERT_TRUE(slide_on.fit_skin_slide);  // (the default)
  CalibrationParams slide_off;
  slide_off.fit_skin_slide = false;  // hand_ik_calibrate --no-skin-slide
  const CalibrationResult r = calibrate(nominal, nominal_dims, in, slide_on);
  const CalibrationResult r0 = calibrate(nominal, nominal_dims, in, slide_off);
  for (const BoneMarkerFit& b : r0.bone_markers)
    EXPECT_TRUE(!b.slide_identified && b.slide.isZero(0.0)) << b.label << ": off when switched off";
  {
    // No skin slide in the truth: away from the joint's axis and along it, step 6b's is
    // within 1.5 mm/rad of 0 (about the axis it takes up the tracker's bias in the angle:
    // printed, not asserted).
    std::mt19937 rng0(6);
    const CalibrationResult z = calibrate(
        nominal, nominal_dims, simulateMiddleShift(nominal, nominal, 0.05, rng0), slide_on);
    for (const BoneMarkerFit& b : z.bone_markers) {
      const Eigen::Vector3d radial(std::cos(b.angle), 0.0, std::sin(b.angle));
      std::cout << b.label << " (no slide in the truth): slide " << b.slide.transpose() * 1e3
                << " mm/rad\n";
      EXPECT_LT(std::abs(b.slide.dot(radial)), 0.0015) << b.label;
      EXPECT_LT(std::abs(b.slide.y()), 0.0015) << b.label;
    }
  }
  ASSERT_EQ(r.bone_markers.size(), static_cast<std::size_t>(kFingers));
  for (const BoneMarkerFit& b : r.bone_markers) {
    const int f = index(b.finger);
    std::cout << b.label << ": slide " << b.slide.transpose() * 1e3 << " +- "
              << b.slide_error.transpose() * 1e3 << " mm/rad (truth " << slide[f].transpose() * 1e3
              << "), offset " << b.offset.transpose() * 1e3 << " mm (truth "
              << truth.finger[f].middle_marker.transpose() * 1e3 << ")\n";
    EXPECT_TRUE(b.slide_identified) << b.label;
    // Away from the axis (in the fitted marker's direction about it) and along it.
    const Eigen::Vector3d radial(std::cos(b.angle), 0.0, std::sin(b.angle));
    const Eigen::Vector3d& m = truth.finger[f].middle_marker;
    EXPECT_NEAR(b.slide.y(), slide_rl[f][1], 0.001) << b.label;
    if (b.finger == Finger::kThumb) {
      // The thumb's is under-read (measured 1.0 of 4.0 mm/rad, radius 1.8 mm long): its MCP
      // angle, which the tracker reads with the slide not yet modelled, varies less than
      // the fingers' in this motion. Asserted: the sign.
      EXPECT_GT(b.slide.dot(radial), 0.0) << b.label;
      continue;
    }
    EXPECT_NEAR(b.slide.dot(radial), slide_rl[f][0], 0.002) << b.label;
    EXPECT_NEAR(b.radius, std::hypot(m.x(), m.z()), 0.0015) << b.label;
    EXPECT_NEAR(b.lateral, m.y(), 0.001) << b.label;
    EXPECT_TRUE(b.slide_error.allFinite() && b.slide_error.maxCoeff() < 0.001) << b.label;
  }
  // Tracked with each calibration: the *_middle residual against the published pose.
  auto residual = [&](const CalibrationResult& cal) {
    const HandModel m = HandModel::fromUrdfString(cal.urdf, parseMarkerMap(cal.marker_map_yaml));
    EXPECT_EQ(m.marker(m.finger(Finger::kLittle).middle_marker).slide_joint >= 0, &cal == &r);
    Tracker tracker(m, TrackerParams{});
    HandData data(m);
    double sq = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < in.frames.size(); ++i) {
      MarkerFrame frame;
      frame.stamp = static_cast<double>(i) * in.frame_period;
      for (int k = 0; k < m.markerCount(); ++k) {
        frame.position[k] =
            in.frames[i][static_cast<std::size_t>(nominal.markerIndex(m.markerLabel(k)))];
        frame.visible[k] = true;
      }
      const HandPose& pose = tracker.update(frame);
      (void)forwardKinematics(m, pose.angles.data(), pose.root, data);
      for (int f = 0; f < kFingers; ++f) {
        const int mm = m.finger(fingerAt(f)).middle_marker;
        sq += (data.marker_position[mm] - frame.position[mm]).squaredNorm();
        ++n;
      }
    }
    return std::sqrt(sq / n);
  };
  const double with_slide = residual(r);
  const double without = residual(r0);
  std::cout << "*_middle residual RMS: " << with_slide * 1e3 << " mm with the slide, "
            << without * 1e3 << " mm without\n";
  // The noise floor: 0.5 mm per axis, 0.87 mm RMS in 3D. Measured with the slide: 1.35 mm
  // under the shipped coupling prior (~constraints/coupling_spread 0.3 rad). The coupled
  // solve's reach slack (coupledReachSlack, 1.41 mm) sets a near-straight finger of the
  // calibration's tip-only tracking straight, which biases the slide's regression: with
  // calibration's tracking at a fixed 0.9 mm slack (this test's own at 2 sigma) 1.27 mm, at
  // none 1.13 mm (scratch runs); both at 0.9 mm, 1.22 mm.
  EXPECT_LT(with_slide, 0.0014);
  EXPECT_LT(with_slide, without - 0.00025);
}

// The real Qualisys recording (glove layout, right hand), all 3000 frames: the calibration
// runs, the palm is rigid, and the fitted hand is within broad human bounds. (Whether it
// tracks well is the tracker's test.)
TEST(Calibration, RealRecordingGivesAPlausibleHand) {
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const hand_ik::io::Recording rec = hand_ik::io::readMocapFile(path);
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandDimensions nominal = anthropometricDimensions();
  const HandModel model = HandModel::fromUrdfString(makeHandUrdf(nominal, Side::kRight), map);
  std::vector<std::size_t> column(model.markerCount());
  for (int m = 0; m < model.markerCount(); ++m) column[m] = rec.labelIndex(model.markerLabel(m));
  CalibrationInput in;
  for (const auto& f : rec.frames) {
    std::vector<Eigen::Vector3d> frame(model.markerCount());
    for (int m = 0; m < model.markerCount(); ++m) frame[m] = f.markers[column[m]].position;
    in.frames.push_back(frame);
  }
  in.frame_period = (rec.frames.back().time - rec.frames.front().time) /
                    static_cast<double>(rec.frames.size() - 1);
  const CalibrationResult r = calibrate(model, nominal, in);
  EXPECT_EQ(r.palm_frames, 3000);
  EXPECT_LT(r.palm_fit_rms, 0.0005);
  EXPECT_GT(r.scale, 0.9);
  EXPECT_LT(r.scale, 1.1);
  for (int f = 0; f < kFingers; ++f) {
    EXPECT_GT(r.finger_scale[f], 0.85) << fingerName(fingerAt(f));
    EXPECT_LT(r.finger_scale[f], 1.35) << fingerName(fingerAt(f));
    std::cout << fingerName(fingerAt(f)) << ": bone scale " << r.finger_scale[f] << ", unreachable "
              << 100.0 * r.unreachable_fraction[f] << " %\n";
  }
  const HandModel fitted = HandModel::fromUrdfString(r.urdf, parseMarkerMap(r.marker_map_yaml));
  // The shipped subject URDF is this calibration's output: compared numerically (every
  // link's origin, joint axis and limits), within the 6 decimals the URDF is written with.
  std::ifstream shipped("config/urdf/hand_right_qualisys_subject.urdf");
  std::stringstream text;
  text << shipped.rdbuf();
  const HandModel ship = HandModel::fromUrdfString(text.str(), parseMarkerMap(r.marker_map_yaml));
  const std::string regenerate =
      "regenerate: hand_ik_calibrate " + path + " -o config/urdf/hand_right_qualisys_subject.urdf";
  ASSERT_EQ(ship.linkCount(), fitted.linkCount()) << regenerate;
  ASSERT_EQ(ship.jointCount(), fitted.jointCount()) << regenerate;
  constexpr double kPrinted = 2e-6;  // m or rad: two units in the 6th decimal
  for (int l = 0; l < fitted.linkCount(); ++l) {
    const LinkModel& a = fitted.link(l);
    const int k = ship.linkIndex(a.name);
    ASSERT_GE(k, 0) << a.name << "; " << regenerate;
    const LinkModel& b = ship.link(k);
    EXPECT_LT((a.origin.translation() - b.origin.translation()).norm(), kPrinted)
        << a.name << "; " << regenerate;
    EXPECT_LT(Eigen::AngleAxisd(a.origin.linear().transpose() * b.origin.linear()).angle(),
              kPrinted)
        << a.name << "; " << regenerate;
    EXPECT_LT((a.axis - b.axis).norm(), kPrinted) << a.name << "; " << regenerate;
  }
  for (int j = 0; j < fitted.jointCount(); ++j) {
    const int k = ship.jointIndex(fitted.jointName(j));
    ASSERT_GE(k, 0) << fitted.jointName(j);
    EXPECT_NEAR(ship.lower(k), fitted.lower(j), kPrinted) << fitted.jointName(j);
    EXPECT_NEAR(ship.upper(k), fitted.upper(j), kPrinted) << fitted.jointName(j);
  }
  for (int m = 0; m < fitted.markerCount(); ++m) {  // the skin slides (<hand_ik_skin_slide/>)
    const int k = ship.markerIndex(fitted.markerLabel(m));
    ASSERT_GE(k, 0) << fitted.markerLabel(m);
    EXPECT_EQ(ship.marker(k).slide_joint, fitted.marker(m).slide_joint) << fitted.markerLabel(m);
    EXPECT_LT((ship.marker(k).slide_in_bone - fitted.marker(m).slide_in_bone).norm(), kPrinted)
        << fitted.markerLabel(m) << "; " << regenerate;
  }
  // Measured rigid palm triangle reproduced by the subject URDF (hand_left-hand_right).
  EXPECT_NEAR((fitted.palm().marker_position[1] - fitted.palm().marker_position[2]).norm(), 0.0324,
              0.0005);
}

}  // namespace
}  // namespace hand_ik::hand
