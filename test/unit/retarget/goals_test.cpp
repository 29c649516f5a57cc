// The retargeting goals on simulated human hands (docs/retargeting.md "Goals"), per
// shipped mapping: pinch, fidelity, correctness (limits, mimic/coupling, steps), no heap
// per frame, and the NaN/invalid-input policy. Prints the figures it asserts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "common/retarget_sim.hpp"
#include "hands.hpp"
#include "support/alloc_counter.hpp"

namespace hand_ik::retarget::test {
using tools::simulatedHands;
namespace {

constexpr double kPi = 3.141592653589793;

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

class Goals : public ::testing::TestWithParam<HandCase> {
 protected:
  void SetUp() override {
    const HandCase& c = GetParam();
    if (!fileExists(c.urdf)) {
      GTEST_SKIP() << c.name << ": robot URDF " << c.urdf
                   << " is absent (set HAND_IK_ROBOT_HANDS to the robot_hands folder)";
    }
    mapping_ = std::make_unique<Mapping>(loadMapping(c.mapping));
    robot_ = std::make_unique<RobotModel>(
        RobotModel::fromUrdfFile(c.urdf, mapping_->root_link, mapping_->couplings));
  }
  std::unique_ptr<Mapping> mapping_;
  std::unique_ptr<RobotModel> robot_;
};

TEST_P(Goals, PinchClosesRobotTips) {
  if (!GetParam().opposes) GTEST_SKIP() << "this hand cannot oppose thumb and index";
  // The simulator's pinch contact at 15 mm (its default) and at 8 mm tip-link distance.
  std::vector<HumanHand> hands = simulatedHands(sourceDir(), "pinch", 12.0);
  const std::vector<HumanHand> close = simulatedHands(sourceDir(), "pinch", 12.0, 100.0, 5, 0.008);
  hands.insert(hands.end(), close.begin(), close.end());
  Retargeter rt(*robot_, *mapping_);
  int frames = 0, met = 0;
  double worst = 0.0;
  std::vector<double> robot_d;
  for (const HumanHand& h : hands) {
    const RetargetResult& r = rt.update(h);
    ASSERT_EQ(r.status, RetargetStatus::kOk);
    const double d = (h.keypoint[1][kKeypointTip] - h.keypoint[0][kKeypointTip]).norm();
    if (d > 0.015) continue;
    ++frames;
    const double rd = r.robot_pinch_distance[1];
    robot_d.push_back(rd);
    worst = std::max(worst, rd);
    if (rd <= 0.010) ++met;
  }
  std::printf(
      "[%s] pinch: %d frames with the human thumb-index tips within 15 mm; robot's "
      "within 10 mm in %d; robot distance median %.2f mm, max %.2f mm\n",
      GetParam().name.c_str(), frames, met, 1e3 * median(robot_d), 1e3 * worst);
  ASSERT_GT(frames, 20) << "the simulated pinch never brought the tips within 15 mm";
  EXPECT_EQ(met, frames);
  EXPECT_LE(worst, 0.010);
}

// The actuated variables that move finger f's tip point.
std::vector<int> tipVariables(const RobotModel& robot, int tip_link) {
  std::vector<int> vars;
  for (int l = tip_link; l >= 0; l = robot.link(l).parent) {
    const int j = robot.link(l).joint;
    if (j < 0 || robot.joint(j).multiplier == 0.0) continue;
    const int a = robot.joint(j).actuated;
    if (std::find(vars.begin(), vars.end(), a) == vars.end()) vars.push_back(a);
  }
  return vars;
}

// The best median direction any pose could reach, for a finger whose tip moves with at most
// two actuated variables (a dense sweep of their bounded ranges, 161 x 161 poses): per frame
// the smallest angle between the human direction and a robot direction of the sweep. -1 for
// a finger with more variables (not swept).
double bestAchievableMedian(const RobotModel& robot, const Mapping& mapping, int f,
                            const std::vector<HumanHand>& hands) {
  const FingerMap& fm = mapping.fingers[static_cast<std::size_t>(f)];
  const int tip_link = robot.linkIndex(fm.tip.link);
  const std::vector<int> vars = tipVariables(robot, tip_link);
  if (vars.empty() || vars.size() > 2) return -1.0;
  constexpr int kSteps = 160;
  RobotData data(robot);
  std::array<double, kMaxActuated> x{};
  const Eigen::Isometry3d palm_inv = mapping.palm.inverse();
  std::vector<Eigen::Vector3d> dirs;
  const int n2 = vars.size() == 2 ? kSteps : 0;
  for (int i = 0; i <= kSteps; ++i) {
    for (int k = 0; k <= n2; ++k) {
      const int idx[2] = {i, k};
      for (std::size_t v = 0; v < vars.size(); ++v) {
        const double lo = robot.actuatedLower(vars[v]), hi = robot.actuatedUpper(vars[v]);
        x[static_cast<std::size_t>(vars[v])] = lo + (hi - lo) * idx[v] / kSteps;
      }
      forwardKinematics(robot, x.data(), data);
      dirs.push_back(
          (palm_inv * (data.link_pose[static_cast<std::size_t>(tip_link)] * fm.tip.offset))
              .normalized());
    }
  }
  std::vector<double> best;
  for (const HumanHand& h : hands) {
    const Eigen::Vector3d hv =
        (h.palm.linear().transpose() *
         (h.keypoint[static_cast<std::size_t>(f)][kKeypointTip] - h.palm.translation()))
            .normalized();
    double c = -1.0;
    for (const Eigen::Vector3d& d : dirs) c = std::max(c, hv.dot(d));
    best.push_back(std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / kPi);
  }
  return median(best);
}

// On the simulator's natural grasps (the "grasp" motion: power, small cylinder, sphere,
// hook, flat, lateral, tip pinch, tripod and key pinch at natural speed).
TEST_P(Goals, FingertipDirectionFollowsTheHuman) {
  const auto hands = simulatedHands(sourceDir(), "grasp", 20.0);
  Retargeter rt(*robot_, *mapping_);
  std::array<std::vector<double>, kFingers> angle;
  for (const HumanHand& h : hands) {
    const RetargetResult& r = rt.update(h);
    ASSERT_EQ(r.status, RetargetStatus::kOk);
    const Eigen::Matrix3d Rh = h.palm.linear().transpose();
    for (int f = 0; f < kFingers; ++f) {
      if (!mapping_->fingers[static_cast<std::size_t>(f)].present) continue;
      const Eigen::Vector3d hv =
          Rh * (h.keypoint[static_cast<std::size_t>(f)][kKeypointTip] - h.palm.translation());
      const Eigen::Vector3d rv = r.tip[static_cast<std::size_t>(f)];  // robot palm frame
      const double c = std::clamp(hv.normalized().dot(rv.normalized()), -1.0, 1.0);
      angle[static_cast<std::size_t>(f)].push_back(std::acos(c) * 180.0 / kPi);
    }
  }
  for (int f = 0; f < kFingers; ++f) {
    if (angle[static_cast<std::size_t>(f)].empty()) continue;
    const double med = median(angle[static_cast<std::size_t>(f)]);
    const double mx = *std::max_element(angle[static_cast<std::size_t>(f)].begin(),
                                        angle[static_cast<std::size_t>(f)].end());
    const double best = bestAchievableMedian(*robot_, *mapping_, f, hands);
    char best_text[64] = "not swept (more than 2 variables)";
    if (best >= 0.0) std::snprintf(best_text, sizeof best_text, "%.2f deg", best);
    std::printf(
        "[%s] fidelity %s: tip direction from the palm, median %.2f deg, max %.2f deg "
        "over %zu frames; best achievable median (sweep) %s\n",
        GetParam().name.c_str(), hand::fingerName(hand::fingerAt(f)), med, mx,
        angle[static_cast<std::size_t>(f)].size(), best_text);
    // The goal is 10 deg for every finger. Where the sweep proves no pose of the robot gets
    // the median below 10 deg (the Mia hand's thumb: its opposition joint ends at -0.63 rad
    // with the tip still 30 deg palmar of the palm plane, where the human thumb lies in the
    // flat, lateral and key-pinch grasps; best achievable 11.6 deg), the goal is missed by
    // the robot's kinematics, and the test asserts that the solver reaches that bound
    // within 0.25 deg: the objective loses nothing the robot could do.
    if (best > 10.0) {
      std::printf(
          "[%s] fidelity %s: GOAL (10 deg) MISSED, %.2f deg; unreachable: best "
          "achievable %.2f deg\n",
          GetParam().name.c_str(), hand::fingerName(hand::fingerAt(f)), med, best);
      EXPECT_LE(med, best + 0.25) << hand::fingerName(hand::fingerAt(f));
    } else {
      EXPECT_LE(med, 10.0) << hand::fingerName(hand::fingerAt(f));
    }
  }
}

TEST_P(Goals, LimitsCouplingsAndStepsHoldEveryFrame) {
  const auto hands = simulatedHands(sourceDir(), "fist,pinch,spread,piano,wrist", 30.0);
  Retargeter rt(*robot_, *mapping_);
  std::array<double, kMaxRobotJoints> last{};
  bool have_last = false;
  double max_step = 0.0, max_limit = 0.0, max_mimic = 0.0;
  int coupled = 0, step_joint = 0, step_frame = 0, frame = 0;
  for (int j = 0; j < robot_->jointCount(); ++j) coupled += robot_->joint(j).is_actuated ? 0 : 1;
  for (const HumanHand& h : hands) {
    const RetargetResult& r = rt.update(h);
    ASSERT_EQ(r.status, RetargetStatus::kOk);
    for (int j = 0; j < robot_->jointCount(); ++j) {
      const RobotJoint& rj = robot_->joint(j);
      const double q = r.q[static_cast<std::size_t>(j)];
      ASSERT_TRUE(std::isfinite(q));
      max_limit = std::max({max_limit, rj.lower - q, q - rj.upper});
      const double master = r.x[static_cast<std::size_t>(rj.actuated)];
      max_mimic = std::max(max_mimic, std::abs(q - (rj.multiplier * master + rj.offset)));
      if (have_last && std::abs(q - last[static_cast<std::size_t>(j)]) > max_step) {
        max_step = std::abs(q - last[static_cast<std::size_t>(j)]);
        step_joint = j;
        step_frame = frame;
      }
    }
    last = r.q;
    have_last = true;
    ++frame;
  }
  std::printf(
      "[%s] correctness over %zu frames at 100 Hz: largest limit violation %.3g rad, "
      "largest mimic/coupling residual %.3g (%d coupled joints), largest joint step "
      "%.4f rad per frame (%s, frame %d)\n",
      GetParam().name.c_str(), hands.size(), std::max(0.0, max_limit), max_mimic, coupled, max_step,
      robot_->joint(step_joint).name.c_str(), step_frame);
  EXPECT_LE(max_limit, 1e-12);
  EXPECT_LE(max_mimic, 1e-12);
  EXPECT_LE(max_step, 0.2);
}

// The gradient the solver's normal equations give (dE/dx = 2 Jᵀr, from the mapped points'
// compact Jacobians, the pinch blocks and the continuity term) against central differences
// of E, on pinch frames (pinch terms on) at poses spread over the bounds.
TEST_P(Goals, GradientMatchesTheObjective) {
  const auto hands = simulatedHands(sourceDir(), "pinch", 3.0);
  Retargeter rt(*robot_, *mapping_);
  const int n = robot_->actuatedCount();
  std::array<double, kMaxActuated> x{}, prev{}, grad{};
  int checked = 0, pinch_frames = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < hands.size(); i += 10) {
    const HumanHand& h = hands[i];
    const double d = (h.keypoint[1][kKeypointTip] - h.keypoint[0][kKeypointTip]).norm();
    pinch_frames += d < mapping_->pinch.release_distance ? 1 : 0;
    for (int a = 0; a < n; ++a) {
      const double lo = robot_->actuatedLower(a), hi = robot_->actuatedUpper(a);
      const double u = std::fmod(0.37 * static_cast<double>(i + 1) + 0.19 * a, 1.0);
      x[static_cast<std::size_t>(a)] = lo + (hi - lo) * (0.1 + 0.8 * u);
      prev[static_cast<std::size_t>(a)] = lo + (hi - lo) * 0.5;
    }
    (void)rt.objectiveAndGradient(h, x.data(), prev.data(), grad.data());
    for (int a = 0; a < n; ++a) {
      constexpr double kH = 1e-6;
      std::array<double, kMaxActuated> xp = x, xm = x;
      xp[static_cast<std::size_t>(a)] += kH;
      xm[static_cast<std::size_t>(a)] -= kH;
      const double fd =
          (rt.objective(h, xp.data(), prev.data()) - rt.objective(h, xm.data(), prev.data())) /
          (2.0 * kH);
      const double g = grad[static_cast<std::size_t>(a)];
      worst = std::max(worst, std::abs(g - fd) / std::max(1e-6, std::abs(fd)));
      EXPECT_NEAR(g, fd, 1e-6 + 1e-5 * std::abs(fd))
          << robot_->joint(robot_->actuatedJoint(a)).name << " at frame " << i;
    }
    ++checked;
  }
  std::printf(
      "[%s] gradient vs central differences: %d poses, %d with the pinch term on, "
      "largest relative difference %.2g\n",
      GetParam().name.c_str(), checked, pinch_frames, worst);
  EXPECT_GT(pinch_frames, 0);
}

TEST_P(Goals, UpdateNeverAllocates) {
  const auto hands = simulatedHands(sourceDir(), "fist,pinch", 4.0);
  Retargeter rt(*robot_, *mapping_);
  (void)rt.update(hands.front());
  hand_ik::test::AllocationCounter counter;
  for (const HumanHand& h : hands) (void)rt.update(h);
  HumanHand bad = hands.back();
  bad.keypoint[2][3].x() = std::nan("");
  (void)rt.update(bad);
  // A cold start after a reset: the FABRIK stage runs on every chain far from its target.
  rt.reset();
  (void)rt.update(hands.back());
  EXPECT_EQ(counter.count(), 0u);
}

TEST_P(Goals, InvalidInputHoldsAndNeverPublishesNaN) {
  const auto hands = simulatedHands(sourceDir(), "fist", 1.0);
  Retargeter rt(*robot_, *mapping_);
  HumanHand bad = hands.front();
  bad.valid = false;
  EXPECT_EQ(rt.update(bad).status, RetargetStatus::kInvalid);
  const RetargetResult first = rt.update(hands.front());
  ASSERT_EQ(first.status, RetargetStatus::kOk);
  HumanHand nan = hands[1];
  nan.palm.translation().y() = std::numeric_limits<double>::infinity();
  const RetargetResult& held = rt.update(nan);
  EXPECT_EQ(held.status, RetargetStatus::kHold);
  for (int j = 0; j < robot_->jointCount(); ++j) {
    EXPECT_EQ(held.q[static_cast<std::size_t>(j)], first.q[static_cast<std::size_t>(j)]);
  }
}

INSTANTIATE_TEST_SUITE_P(ShippedHands, Goals, ::testing::ValuesIn(shippedHands()),
                         [](const ::testing::TestParamInfo<HandCase>& p) { return p.param.name; });

}  // namespace
}  // namespace hand_ik::retarget::test
