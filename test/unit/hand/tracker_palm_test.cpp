// The palm filter (~continuity/palm_acceleration; docs/method.md, "Palm filter"): a
// constant-velocity Kalman filter of the palm markers' rigid pose. At the default 0.5 m/s² it
// cuts the rigid fit's noise on a still hand by about 40 %; it follows a palm at constant
// velocity without lag, restarts from the fit when the palm jumps, is off at 0 and allocates
// nothing per frame.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include <Eigen/Eigenvalues>

#include "hand_ik/hand/tracker.hpp"
#include "support/alloc_counter.hpp"
#include "tracker/model.hpp"
#include "tracker_test_util.hpp"

namespace hand_ik::hand::test {
namespace {

TrackerParams withPalmFilter(double acceleration) {
  TrackerParams p;
  p.continuity.palm_acceleration = acceleration;
  return p;
}

/// A loose open hand (away from the two-solution range of the coupled fingers).
Angles openPose() {
  std::array<std::array<double, 3>, kFingers> a{};
  a[0] = {0.2, 0.3, 0.4};
  for (int f = 1; f < kFingers; ++f) a[f] = {0.0, 0.4, 0.6};
  return coupledPose(a);
}

/// The palm at time t moving at constant linear (m/s) and angular (rad/s) velocity.
Eigen::Isometry3d uniformPalm(double t, const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
  Eigen::Isometry3d r = rootPose(0.0);
  r.translation() += v * t;
  const double angle = w.norm() * t;
  if (angle > 0.0)
    r.linear() = Eigen::AngleAxisd(angle, w.normalized()).toRotationMatrix() * r.linear();
  return r;
}

/// RMS error (m) of the five finger roots (MCP, thumb CMC) over `frames` frames of a still
/// hand whose markers carry Gaussian noise of `sigma` per axis.
double stillRootError(const HandModel& model, const TrackerParams& params, double sigma,
                      int frames) {
  Tracker tracker(model, params);
  HandData data(model);
  fk(model, openPose(), rootPose(0.0), data);
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, sigma);
  double sum = 0.0;
  int count = 0;
  for (int i = 0; i < frames; ++i) {
    MarkerFrame frame = frameFrom(model, data, 0.01 * i);
    for (int m = 0; m < model.markerCount(); ++m)
      frame.position[m] += Eigen::Vector3d(n(rng), n(rng), n(rng));
    const HandPose& pose = tracker.update(frame);
    if (i < 50) continue;  // the filter's start
    for (int f = 0; f < kFingers; ++f) {
      sum += (pose.joints[f][1] - truthJoint(model, data, f, 1)).squaredNorm();
      ++count;
    }
  }
  return std::sqrt(sum / count);
}

TEST(PalmFilter, ReducesTheRigidFitsNoiseOnAStillHand) {
  for (const std::string layout : {"seed", "glove"}) {
    const HandModel model = loadModel("right", layout);
    const double raw = stillRootError(model, withPalmFilter(0.0), 0.0005, 400);
    const double filtered = stillRootError(model, TrackerParams{}, 0.0005, 400);  // the default
    std::printf("%s: finger-root RMS error %.3f mm from the fit, %.3f mm filtered (ratio %.2f)\n",
                layout.c_str(), raw * 1e3, filtered * 1e3, filtered / raw);
    EXPECT_LT(filtered, 0.7 * raw) << layout;  // measured 0.58 (seed), 0.52 (glove)
  }
}

// The filter's measurement model is the scatter of what it measures: steps 1-2's refined
// palm (the markers' fit refined with the five CGA joints built from the same markers),
// filter off, over noisy frames of a still hand. About each principal axis the rotation's
// std and the centroid's are within 10 % of the model's; the three markers' own fit (σ²/J, the
// joints left out) would understate the glove's rotation noise, which is printed beside.
TEST(PalmFilter, MeasurementModelIsTheRefinedFitsScatter) {
  for (const std::string layout : {"seed", "glove"}) {
    const HandModel model = loadModel("right", layout);
    const TrackerParams params = withPalmFilter(0.0);
    const tracker::Model internal(model, params);
    Tracker tracker(model, params);
    HandData data(model);
    const Eigen::Isometry3d truth = rootPose(0.0);
    fk(model, openPose(), truth, data);
    std::mt19937 rng(17);
    std::normal_distribution<double> n(0.0, params.solver.marker_noise);
    Eigen::Vector3d angle_var = Eigen::Vector3d::Zero();
    Eigen::Matrix3d centroid_scatter = Eigen::Matrix3d::Zero();
    int count = 0;
    for (int i = 0; i < 4000; ++i) {
      MarkerFrame frame = frameFrom(model, data, 0.01 * i);
      for (int m = 0; m < model.markerCount(); ++m)
        frame.position[m] += Eigen::Vector3d(n(rng), n(rng), n(rng));
      const HandPose& pose = tracker.update(frame);
      ASSERT_NE(pose.status, FrameStatus::kHold) << i;
      const Eigen::AngleAxisd e(truth.linear().transpose() * pose.root.linear());
      const Eigen::Vector3d in_axes = internal.palm_axes.transpose() * (e.angle() * e.axis());
      angle_var += in_axes.cwiseAbs2();
      // The centroid's error in hand_root axes, where the model's covariance is.
      const Eigen::Vector3d dc = truth.linear().transpose() * (pose.root * internal.palm_centroid -
                                                               truth * internal.palm_centroid);
      centroid_scatter += dc * dc.transpose();
      ++count;
    }
    // The three markers' fit alone: σ² / J_k about the same axes.
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& m : model.palm().marker_position) {
      const Eigen::Vector3d r = m - internal.palm_centroid;
      inertia += r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose();
    }
    for (int k = 0; k < 3; ++k) {
      const double measured = std::sqrt(angle_var[k] / count);
      const double modelled = internal.palm_angle_sigma[static_cast<std::size_t>(k)];
      const Eigen::Vector3d axis = internal.palm_axes.col(k);
      const double markers_only = params.solver.marker_noise / std::sqrt(axis.dot(inertia * axis));
      std::printf("%s axis %d: rotation std %.4f rad measured, %.4f modelled, %.4f markers only\n",
                  layout.c_str(), k, measured, modelled, markers_only);
      EXPECT_NEAR(measured / modelled, 1.0, 0.1) << layout << " axis " << k;
    }
    // The centroid about the principal axes of its modelled covariance.
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> centroid(internal.palm_centroid_cov);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d axis = centroid.eigenvectors().col(k);
      const double measured = std::sqrt(axis.dot(centroid_scatter * axis) / count);
      const double modelled = std::sqrt(centroid.eigenvalues()[k]);
      std::printf("%s centroid axis %d: std %.3f mm measured, %.3f mm modelled\n", layout.c_str(),
                  k, measured * 1e3, modelled * 1e3);
      EXPECT_NEAR(measured / modelled, 1.0, 0.1) << layout << " centroid axis " << k;
    }
  }
}

TEST(PalmFilter, FollowsAPalmAtConstantVelocityWithoutLag) {
  // The constant-velocity model is exact for a uniformly moving palm: once the rates are
  // learnt, the filtered pose is the true one (exact frames).
  const HandModel model = loadModel("right", "glove");
  Tracker tracker(model, withPalmFilter(2.0));
  HandData data(model);
  const Eigen::Vector3d v(0.4, -0.2, 0.1);
  const Eigen::Vector3d w(0.5, 1.0, -0.3);
  double worst = 0.0;
  for (int i = 0; i < 200; ++i) {
    const double t = 0.01 * i;
    fk(model, openPose(), uniformPalm(t, v, w), data);
    const HandPose& pose = tracker.update(frameFrom(model, data, t));
    ASSERT_EQ(pose.status, i == 0 ? FrameStatus::kReset : FrameStatus::kOk) << i;
    if (i < 100) continue;
    worst = std::max(worst, (pose.root.translation() - data.link_pose[0].translation()).norm());
    for (int f = 0; f < kFingers; ++f)
      worst = std::max(worst, (pose.joints[f][1] - truthJoint(model, data, f, 1)).norm());
  }
  std::printf("constant-velocity palm: largest root error after 1 s %.2e m\n", worst);
  EXPECT_LT(worst, 1e-5);
}

TEST(PalmFilter, RestartsFromTheFitWhenThePalmJumps) {
  // A palm 5 cm from its prediction is beyond the innovation gate: that frame is the fit's
  // (exact frames), not a pull towards the old pose.
  const HandModel model = loadModel("right", "seed");
  Tracker tracker(model, withPalmFilter(2.0));
  HandData data(model);
  for (int i = 0; i < 20; ++i) {
    fk(model, openPose(), rootPose(0.0), data);
    (void)tracker.update(frameFrom(model, data, 0.01 * i));
  }
  Eigen::Isometry3d moved = rootPose(0.0);
  moved.translation() += Eigen::Vector3d(0.05, 0.0, 0.0);
  fk(model, openPose(), moved, data);
  const HandPose& pose = tracker.update(frameFrom(model, data, 0.2));
  EXPECT_LT((pose.root.translation() - moved.translation()).norm(), 1e-6);
  EXPECT_LT(Eigen::AngleAxisd(pose.root.linear().transpose() * moved.linear()).angle(), 1e-6);
}

TEST(PalmFilter, OffAtZeroIsTheFit) {
  // 0 (the default): each frame's rigid fit as it is; on exact frames of a moving palm the
  // root is exact in every frame, where the filter (accelerating palm) lags a little.
  const HandModel model = loadModel("right", "seed");
  Tracker off(model, withPalmFilter(0.0));
  Tracker on(model, withPalmFilter(2.0));
  HandData data(model);
  double off_worst = 0.0;
  double on_worst = 0.0;
  for (int i = 0; i < 100; ++i) {
    const double t = 0.01 * i;
    fk(model, openPose(), rootPose(3.0 * t), data);
    const MarkerFrame frame = frameFrom(model, data, t);
    off_worst = std::max(
        off_worst, (off.update(frame).root.translation() - data.link_pose[0].translation()).norm());
    on_worst = std::max(
        on_worst, (on.update(frame).root.translation() - data.link_pose[0].translation()).norm());
  }
  std::printf("accelerating palm, exact frames: root error %.2e m off, %.2e m filtered\n",
              off_worst, on_worst);
  EXPECT_LT(off_worst, 1e-9);
  EXPECT_GT(on_worst, off_worst);
  EXPECT_LT(on_worst, 2e-4);
}

TEST(PalmFilter, UpdateDoesNotAllocate) {
  const HandModel model = loadModel("right", "glove");
  Tracker tracker(model, withPalmFilter(2.0));
  HandData data(model);
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 0.0005);
  std::size_t allocations = 0;
  for (int i = 0; i < 100; ++i) {
    fk(model, openPose(), rootPose(0.01 * i), data);
    MarkerFrame frame = frameFrom(model, data, 0.01 * i);
    for (int m = 0; m < model.markerCount(); ++m)
      frame.position[m] += Eigen::Vector3d(n(rng), n(rng), n(rng));
    hand_ik::test::AllocationCounter counter;
    (void)tracker.update(frame);
    if (i > 0) allocations += counter.count();
  }
  EXPECT_EQ(allocations, 0u);
}

}  // namespace
}  // namespace hand_ik::hand::test
