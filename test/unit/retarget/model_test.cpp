// hand_ik::retarget's robot model and mapping: URDF parsing with <mimic> joints and declared
// couplings, the actuated variables' bounds, forward kinematics against a hand computation,
// and configuration errors that name the joint, link or key.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "hand_ik/retarget/retargeter.hpp"
#include "hands.hpp"

namespace hand_ik::retarget::test {
namespace {

// A two-finger toy: finger a (two hinges about z, 0.05 + 0.04 m), finger b whose b1 mimics
// a1 (multiplier -0.5, offset 0.1), and b2 coupled to b1 by the mapping.
const char* const kToy = R"(<robot name="toy">
  <link name="base"/>
  <link name="a1"/><link name="a2"/><link name="a_tip"/>
  <link name="b1"/><link name="b2"/><link name="b_tip"/>
  <joint name="ja1" type="revolute"><parent link="base"/><child link="a1"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="ja2" type="revolute"><parent link="a1"/><child link="a2"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 0 1"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="ja_tip" type="fixed"><parent link="a2"/><child link="a_tip"/><origin xyz="0.04 0 0"/></joint>
  <joint name="jb1" type="revolute"><parent link="base"/><child link="b1"/>
    <origin xyz="0.1 0.03 0"/><axis xyz="0 0 1"/><limit lower="-0.2" upper="0.4" effort="1" velocity="1"/>
    <mimic joint="ja1" multiplier="-0.5" offset="0.1"/></joint>
  <joint name="jb2" type="revolute"><parent link="b1"/><child link="b2"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="jb_tip" type="fixed"><parent link="b2"/><child link="b_tip"/><origin xyz="0.04 0 0"/></joint>
</robot>)";

TEST(RetargetModel, MimicAndCouplingFoldIntoActuatedVariables) {
  const RobotModel m = RobotModel::fromUrdfString(kToy, "", {{"jb2", "jb1", 2.0, 0.0}});
  EXPECT_EQ(m.jointCount(), 4);
  ASSERT_EQ(m.actuatedCount(), 2);  // ja1, ja2
  const RobotJoint& b1 = m.joint(m.jointIndex("jb1"));
  const RobotJoint& b2 = m.joint(m.jointIndex("jb2"));
  EXPECT_FALSE(b1.is_actuated);
  EXPECT_EQ(m.actuatedJoint(b1.actuated), m.jointIndex("ja1"));
  EXPECT_DOUBLE_EQ(b1.multiplier, -0.5);
  EXPECT_DOUBLE_EQ(b1.offset, 0.1);
  // jb2 = 2 jb1 = 2 (-0.5 ja1 + 0.1) = -ja1 + 0.2
  EXPECT_DOUBLE_EQ(b2.multiplier, -1.0);
  EXPECT_DOUBLE_EQ(b2.offset, 0.2);
  // ja1's bounds: own [-1, 1]; jb1 in [-0.2, 0.4] -> ja1 in [-0.6, 0.6]; jb2 in [-2, 2] ->
  // [-1.8, 2.2].
  const int a = b1.actuated;
  EXPECT_NEAR(m.actuatedLower(a), -0.6, 1e-12);
  EXPECT_NEAR(m.actuatedUpper(a), 0.6, 1e-12);
}

TEST(RetargetModel, ForwardKinematicsOfAPlanarFinger) {
  const RobotModel m = RobotModel::fromUrdfString(kToy);
  RobotData d(m);
  double x[kMaxActuated] = {};
  const int a1 = m.joint(m.jointIndex("ja1")).actuated;
  const int a2 = m.joint(m.jointIndex("ja2")).actuated;
  x[a1] = 0.3;
  x[a2] = 0.7;
  forwardKinematics(m, x, d);
  const Eigen::Vector3d tip =
      d.link_pose[static_cast<std::size_t>(m.linkIndex("a_tip"))].translation();
  const Eigen::Vector3d expected(0.1 + 0.05 * std::cos(0.3) + 0.04 * std::cos(1.0),
                                 0.05 * std::sin(0.3) + 0.04 * std::sin(1.0), 0.0);
  EXPECT_LT((tip - expected).norm(), 1e-12);
  // The mimic joint follows: jb1 = -0.5 * 0.3 + 0.1.
  EXPECT_NEAR(d.q[static_cast<std::size_t>(m.jointIndex("jb1"))], -0.05, 1e-15);
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const RetargetError& e) {
    return e.what();
  }
  return "";
}

TEST(RetargetModel, ConfigurationErrorsNameTheItem) {
  std::string bad_mimic = kToy;
  bad_mimic.replace(bad_mimic.find("mimic joint=\"ja1\""), 17, "mimic joint=\"jzz\"");
  EXPECT_NE(errorOf([&] { (void)RobotModel::fromUrdfString(bad_mimic); }).find("'jzz'"),
            std::string::npos);
  EXPECT_NE(errorOf([&] {
              (void)RobotModel::fromUrdfString(kToy, "no_such_link");
            }).find("'no_such_link'"),
            std::string::npos);
  EXPECT_NE(errorOf([&] {
              (void)RobotModel::fromUrdfString(kToy, "", {{"jq", "ja1", 1, 0}});
            }).find("'jq'"),
            std::string::npos);
  EXPECT_NE(errorOf([&] {
              (void)RobotModel::fromUrdfString(kToy, "", {{"jb1", "ja2", 1, 0}});
            }).find("already a <mimic>"),
            std::string::npos);
  // A coupling cycle.
  EXPECT_NE(
      errorOf([&] {
        (void)RobotModel::fromUrdfString(kToy, "", {{"ja2", "jb2", 1, 0}, {"jb2", "ja2", 1, 0}});
      }).find("cycle"),
      std::string::npos);
  // Coupled limits with no common range: jb2 = ja2 + 5 within [-2, 2] while ja2 in [0, 1.5].
  EXPECT_NE(errorOf([&] {
              (void)RobotModel::fromUrdfString(kToy, "", {{"jb2", "ja2", 1, 5}});
            }).find("'ja2'"),
            std::string::npos);
  EXPECT_NE(errorOf([&] {
              (void)RobotModel::fromUrdfFile("/no/such/file.urdf");
            }).find("/no/such/file.urdf"),
            std::string::npos);
}

TEST(RetargetMapping, ErrorsNameTheKey) {
  auto err = [](const std::string& yaml) {
    return errorOf([&] { (void)parseMapping(yaml, "m.yaml"); });
  };
  EXPECT_NE(err("fingers: {index: {link: a_tip}}\nscael: 1").find("`scael`"), std::string::npos);
  EXPECT_NE(err("fingers: {index: {link: a_tip}}\nscale: -1").find("`scale`"), std::string::npos);
  EXPECT_NE(err("fingers: {pinky: {link: a_tip}}").find("`fingers/pinky`"), std::string::npos);
  EXPECT_NE(err("fingers: {index: {offset: [0, 0, 0]}}").find("`fingers/index/link`"),
            std::string::npos);
  EXPECT_NE(err("fingers: {index: {link: a, offset: [0, 0]}}").find("`fingers/index/offset`"),
            std::string::npos);
  EXPECT_NE(err("fingers: {index: {link: a, keypoint: knuckle}}").find("`fingers/index/keypoint`"),
            std::string::npos);
  EXPECT_NE(
      err("fingers: {index: {link: a}}\npinch: {fingers: [middle]}").find("`pinch/fingers[0]`"),
      std::string::npos);
  EXPECT_NE(err("fingers: {index: {link: a}}\npinch: {contact_distance: 0.06}")
                .find("`pinch/release_distance`"),
            std::string::npos);
  EXPECT_NE(err("fingers: {index: {link: a}}\npalm_frame: {x_axis: [1, 0, 0], z_axis: [2, 0, 0]}")
                .find("`palm_frame/z_axis`"),
            std::string::npos);
  EXPECT_NE(err("robot: x").find("`fingers`"), std::string::npos);
  EXPECT_NE(
      err("fingers: {index: {link: a}}\ncouplings: [{joint: j}]").find("`couplings[0]/master`"),
      std::string::npos);
  EXPECT_NE(
      errorOf([] { (void)loadMapping("/no/such/mapping.yaml"); }).find("/no/such/mapping.yaml"),
      std::string::npos);
}

TEST(RetargetMapping, RetargeterNamesAMissingLink) {
  const RobotModel m = RobotModel::fromUrdfString(kToy);
  const Mapping map =
      parseMapping("fingers: {index: {link: a_tip}, middle: {link: c_tip}}", "m.yaml");
  const std::string e = errorOf([&] { Retargeter r(m, map); });
  EXPECT_NE(e.find("`fingers/middle/link`"), std::string::npos) << e;
  EXPECT_NE(e.find("'c_tip'"), std::string::npos) << e;
}

TEST(RetargetMapping, ShippedMappingsLoad) {
  for (const HandCase& c : shippedHands()) {
    SCOPED_TRACE(c.mapping);
    const Mapping m = loadMapping(c.mapping);
    EXPECT_TRUE(m.fingers[0].present);
    EXPECT_TRUE(m.fingers[1].present);
  }
}

}  // namespace
}  // namespace hand_ik::retarget::test

namespace hand_ik::retarget::test {
namespace {

// The toy's tip targets from a known pose: the solver, cold, puts both tips back on them,
// with the FABRIK stage (finger a: a chain of its two parallel hinges; finger b: only jb2,
// since jb1 is a <mimic> joint) and without it.
TEST(RetargetSolver, ColdStartReachesReachableTargetsWithAndWithoutFabrik) {
  const RobotModel m = RobotModel::fromUrdfString(kToy);
  RobotData d(m);
  double x[kMaxActuated] = {};
  x[m.joint(m.jointIndex("ja1")).actuated] = 0.35;
  x[m.joint(m.jointIndex("ja2")).actuated] = 0.9;
  x[m.joint(m.jointIndex("jb2")).actuated] = -0.6;
  forwardKinematics(m, x, d);
  HumanHand h;
  h.valid = true;
  for (auto& f : h.keypoint) f.fill(Eigen::Vector3d::Zero());
  h.keypoint[1][kKeypointTip] =
      d.link_pose[static_cast<std::size_t>(m.linkIndex("a_tip"))].translation();
  h.keypoint[2][kKeypointTip] =
      d.link_pose[static_cast<std::size_t>(m.linkIndex("b_tip"))].translation();
  for (const bool fabrik : {true, false}) {
    SCOPED_TRACE(fabrik ? "with FABRIK" : "Gauss-Newton alone");
    Mapping map = parseMapping("fingers: {index: {link: a_tip}, middle: {link: b_tip}}", "toy");
    map.solver.use_fabrik = fabrik;
    Retargeter r(m, map);
    EXPECT_TRUE(r.fabrikFinger(1));
    EXPECT_TRUE(r.fabrikFinger(2));
    const RetargetResult& out = r.update(h);
    ASSERT_EQ(out.status, RetargetStatus::kOk);
    EXPECT_LT(out.finger_error[1], 1e-6);
    EXPECT_LT(out.finger_error[2], 1e-6);
    EXPECT_EQ(out.saturated_count, 0);
  }
  // Without the mimic (ja1 then moves finger a only, so FABRIK takes both of its hinges),
  // one Gauss-Newton iteration after the cold start: FABRIK has already solved finger a's
  // planar chain; Gauss-Newton alone has not.
  std::string free_toy = kToy;
  const std::size_t mimic = free_toy.find("<mimic");
  free_toy.erase(mimic, free_toy.find("/>", mimic) + 2 - mimic);
  const RobotModel free_model = RobotModel::fromUrdfString(free_toy);
  std::array<double, 2> one_step{};
  for (const bool fabrik : {true, false}) {
    Mapping map = parseMapping("fingers: {index: {link: a_tip}}", "toy");
    map.solver.use_fabrik = fabrik;
    map.solver.max_iterations = 1;
    map.solver.cold_start_iterations = 1;
    Retargeter r(free_model, map);
    one_step[fabrik ? 0 : 1] = r.update(h).finger_error[1];
  }
  std::printf("finger a after one iteration: %.3g m with FABRIK, %.3g m without\n", one_step[0],
              one_step[1]);
  EXPECT_LT(one_step[0], 1e-4);
  EXPECT_GT(one_step[1], 10.0 * one_step[0]);
}

// FABRIK on a warm frame whose target jumped (here 6 cm, as after a reacquisition): with one
// Gauss-Newton iteration allowed, finger a lands on the new target only with the FABRIK stage.
TEST(RetargetSolver, TargetJumpOnAWarmFrameRunsFabrik) {
  std::string free_toy = kToy;
  const std::size_t mimic = free_toy.find("<mimic");
  free_toy.erase(mimic, free_toy.find("/>", mimic) + 2 - mimic);
  const RobotModel m = RobotModel::fromUrdfString(free_toy);
  RobotData d(m);
  auto handAt = [&](double q1, double q2) {
    double x[kMaxActuated] = {};
    x[m.joint(m.jointIndex("ja1")).actuated] = q1;
    x[m.joint(m.jointIndex("ja2")).actuated] = q2;
    forwardKinematics(m, x, d);
    HumanHand h;
    h.valid = true;
    for (auto& f : h.keypoint) f.fill(Eigen::Vector3d::Zero());
    h.keypoint[1][kKeypointTip] =
        d.link_pose[static_cast<std::size_t>(m.linkIndex("a_tip"))].translation();
    return h;
  };
  const HumanHand before = handAt(-0.3, 0.2), after = handAt(0.5, 1.2);
  ASSERT_GT((after.keypoint[1][kKeypointTip] - before.keypoint[1][kKeypointTip]).norm(), 0.05);
  std::array<double, 2> error{};
  for (const bool fabrik : {true, false}) {
    Mapping map = parseMapping("fingers: {index: {link: a_tip}}", "toy");
    map.solver.use_fabrik = fabrik;
    map.solver.continuity = 0.0;
    map.solver.max_iterations = 1;
    Retargeter r(m, map);
    ASSERT_LT(r.update(before).finger_error[1], 1e-6);  // cold: up to 200 iterations
    error[fabrik ? 0 : 1] = r.update(after).finger_error[1];
  }
  std::printf("finger a one iteration after a 6 cm jump: %.3g m with FABRIK, %.3g m without\n",
              error[0], error[1]);
  EXPECT_LT(error[0], 1e-4);
  EXPECT_GT(error[1], 10.0 * error[0]);
}

}  // namespace
}  // namespace hand_ik::retarget::test
