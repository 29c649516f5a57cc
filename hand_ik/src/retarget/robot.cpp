#include "hand_ik/retarget/robot.hpp"

#include "hand_ik/io/urdf_pose.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

#include <urdf_parser/urdf_parser.h>

namespace hand_ik::retarget {

namespace {

std::string joinProblems(const std::vector<std::string>& problems) {
  std::string out;
  for (std::size_t i = 0; i < problems.size(); ++i) {
    if (i > 0) out += "; ";
    out += problems[i];
  }
  return out;
}

}  // namespace

RobotModel RobotModel::fromUrdfFile(const std::string& path, const std::string& root_link,
                                    const std::vector<Coupling>& couplings) {
  std::ifstream in(path);
  if (!in) throw RetargetError("robot URDF " + path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return fromUrdfString(ss.str(), root_link, couplings);
  } catch (const RetargetError& e) {
    throw RetargetError("robot URDF " + path + ": " + e.what());
  }
}

RobotModel RobotModel::fromUrdfString(const std::string& urdf_xml, const std::string& root_link,
                                      const std::vector<Coupling>& couplings) {
  const urdf::ModelInterfaceSharedPtr urdf = urdf::parseURDF(urdf_xml);
  if (!urdf) throw RetargetError("not a valid URDF (urdfdom could not parse it)");
  urdf::LinkConstSharedPtr root = root_link.empty() ? urdf->getRoot() : urdf->getLink(root_link);
  if (!root) {
    throw RetargetError("URDF robot '" + urdf->getName() + "' has no link '" + root_link + "'");
  }
  RobotModel model;
  model.name_ = urdf->getName();
  std::vector<std::string> problems;
  std::vector<urdf::JointConstSharedPtr> urdf_joint;  // per model joint

  std::function<void(const urdf::LinkConstSharedPtr&, int)> visit =
      [&](const urdf::LinkConstSharedPtr& l, int parent) {
        const int me = static_cast<int>(model.links_.size());
        RobotLink lm;
        lm.name = l->name;
        lm.parent = parent;
        if (parent >= 0) {
          const urdf::JointConstSharedPtr& j = l->parent_joint;
          lm.origin = io::toIsometry(j->parent_to_joint_origin_transform);
          const int type = j->type;
          if (type == urdf::Joint::REVOLUTE || type == urdf::Joint::CONTINUOUS ||
              type == urdf::Joint::PRISMATIC) {
            Eigen::Vector3d axis(j->axis.x, j->axis.y, j->axis.z);
            if (!(axis.norm() > 0.0) || !axis.allFinite()) {
              problems.push_back("joint '" + j->name + "' has a zero or invalid axis");
              axis = Eigen::Vector3d::UnitZ();
            }
            lm.axis = axis.normalized();
            for (int k = 0; k < 3; ++k) {
              if (std::abs(lm.axis[k]) == 1.0) {
                lm.axis_index = k;
                lm.axis_sign = lm.axis[k];
              }
            }
            RobotJoint rj;
            rj.name = j->name;
            rj.link = me;
            rj.type = type == urdf::Joint::PRISMATIC    ? JointType::kPrismatic
                      : type == urdf::Joint::CONTINUOUS ? JointType::kContinuous
                                                        : JointType::kRevolute;
            if (type == urdf::Joint::CONTINUOUS || !j->limits) {
              if (type != urdf::Joint::CONTINUOUS) {
                problems.push_back("joint '" + j->name + "' has no <limit>");
              }
              rj.lower = -std::numeric_limits<double>::infinity();
              rj.upper = std::numeric_limits<double>::infinity();
            } else {
              rj.lower = j->limits->lower;
              rj.upper = j->limits->upper;
              if (!(rj.lower <= rj.upper)) {
                problems.push_back("joint '" + j->name + "' has lower limit > upper limit");
              }
            }
            lm.joint = static_cast<int>(model.joints_.size());
            model.joints_.push_back(rj);
            urdf_joint.push_back(j);
          } else if (type != urdf::Joint::FIXED) {
            problems.push_back("joint '" + j->name +
                               "' is neither revolute, continuous, prismatic nor fixed");
          }
        }
        model.links_.push_back(lm);
        for (const auto& c : l->child_links) visit(c, me);
      };
  visit(root, -1);
  if (model.linkCount() > kMaxRobotLinks) {
    problems.push_back("the tree has " + std::to_string(model.linkCount()) +
                       " links, more than kMaxRobotLinks = " + std::to_string(kMaxRobotLinks));
  }
  if (model.jointCount() > kMaxRobotJoints) {
    problems.push_back(
        "the tree has " + std::to_string(model.jointCount()) +
        " movable joints, more than kMaxRobotJoints = " + std::to_string(kMaxRobotJoints));
  }
  if (!problems.empty()) throw RetargetError(joinProblems(problems));

  // Each joint's master: <mimic> from the URDF, or a declared coupling.
  const int nj = model.jointCount();
  std::vector<int> master(static_cast<std::size_t>(nj), -1);
  std::vector<double> mult(static_cast<std::size_t>(nj), 1.0), off(static_cast<std::size_t>(nj));
  for (int j = 0; j < nj; ++j) {
    const auto& mimic = urdf_joint[static_cast<std::size_t>(j)]->mimic;
    if (!mimic) continue;
    const int m = model.jointIndex(mimic->joint_name);
    if (m < 0) {
      problems.push_back("joint '" + model.joints_[static_cast<std::size_t>(j)].name +
                         "' mimics '" + mimic->joint_name +
                         "', which is no movable joint of the tree");
      continue;
    }
    master[static_cast<std::size_t>(j)] = m;
    mult[static_cast<std::size_t>(j)] = mimic->multiplier;
    off[static_cast<std::size_t>(j)] = mimic->offset;
  }
  for (const Coupling& c : couplings) {
    const int j = model.jointIndex(c.joint);
    const int m = model.jointIndex(c.master);
    if (j < 0) problems.push_back("coupling: no movable joint '" + c.joint + "'");
    if (m < 0)
      problems.push_back("coupling of '" + c.joint + "': no movable joint '" + c.master + "'");
    if (j < 0 || m < 0) continue;
    if (master[static_cast<std::size_t>(j)] >= 0) {
      problems.push_back("coupling: joint '" + c.joint + "' is already a <mimic> joint");
      continue;
    }
    if (!std::isfinite(c.multiplier) || !std::isfinite(c.offset)) {
      problems.push_back("coupling of '" + c.joint + "': multiplier and offset must be finite");
      continue;
    }
    master[static_cast<std::size_t>(j)] = m;
    mult[static_cast<std::size_t>(j)] = c.multiplier;
    off[static_cast<std::size_t>(j)] = c.offset;
  }
  if (!problems.empty()) throw RetargetError(joinProblems(problems));

  // Resolve chains of mimics to the actuated root: q = mult * x + off.
  for (int j = 0; j < nj; ++j) {
    RobotJoint& rj = model.joints_[static_cast<std::size_t>(j)];
    double m = 1.0, o = 0.0;
    int k = j, hops = 0;
    while (master[static_cast<std::size_t>(k)] >= 0) {
      // q_k = mult_k * q_master + off_k
      o = o + m * off[static_cast<std::size_t>(k)];
      m = m * mult[static_cast<std::size_t>(k)];
      k = master[static_cast<std::size_t>(k)];
      if (++hops > nj) {
        throw RetargetError("joint '" + rj.name + "': its <mimic>/coupling chain is a cycle");
      }
    }
    rj.multiplier = m;
    rj.offset = o;
    rj.is_actuated = (k == j);
    rj.actuated = k;  // joint index for now, variable index below
  }
  std::vector<int> var_of_joint(static_cast<std::size_t>(nj), -1);
  for (int j = 0; j < nj; ++j) {
    if (model.joints_[static_cast<std::size_t>(j)].is_actuated) {
      var_of_joint[static_cast<std::size_t>(j)] = static_cast<int>(model.act_joint_.size());
      model.act_joint_.push_back(j);
      model.act_lower_.push_back(model.joints_[static_cast<std::size_t>(j)].lower);
      model.act_upper_.push_back(model.joints_[static_cast<std::size_t>(j)].upper);
    }
  }
  if (model.actuatedCount() > kMaxActuated) {
    throw RetargetError(
        "the robot has " + std::to_string(model.actuatedCount()) +
        " actuated joints, more than kMaxActuated = " + std::to_string(kMaxActuated));
  }
  for (int j = 0; j < nj; ++j) {
    RobotJoint& rj = model.joints_[static_cast<std::size_t>(j)];
    rj.actuated = var_of_joint[static_cast<std::size_t>(rj.actuated)];
    if (rj.is_actuated || rj.multiplier == 0.0) continue;
    // lower <= m x + o <= upper  ->  bounds on x.
    double lo = (rj.lower - rj.offset) / rj.multiplier;
    double hi = (rj.upper - rj.offset) / rj.multiplier;
    if (rj.multiplier < 0.0) std::swap(lo, hi);
    auto& al = model.act_lower_[static_cast<std::size_t>(rj.actuated)];
    auto& au = model.act_upper_[static_cast<std::size_t>(rj.actuated)];
    al = std::max(al, lo);
    au = std::min(au, hi);
  }
  for (int a = 0; a < model.actuatedCount(); ++a) {
    if (!(model.act_lower_[static_cast<std::size_t>(a)] <=
          model.act_upper_[static_cast<std::size_t>(a)])) {
      problems.push_back(
          "joint '" +
          model.joints_[static_cast<std::size_t>(model.act_joint_[static_cast<std::size_t>(a)])]
              .name +
          "': its limits and those of the joints coupled to it leave no common range");
    }
  }
  if (!problems.empty()) throw RetargetError(joinProblems(problems));
  return model;
}

int RobotModel::linkIndex(std::string_view name) const noexcept {
  for (int i = 0; i < linkCount(); ++i) {
    if (links_[static_cast<std::size_t>(i)].name == name) return i;
  }
  return -1;
}

int RobotModel::jointIndex(std::string_view name) const noexcept {
  for (int i = 0; i < jointCount(); ++i) {
    if (joints_[static_cast<std::size_t>(i)].name == name) return i;
  }
  return -1;
}

bool RobotModel::isAncestor(int ancestor, int link) const noexcept {
  for (int l = link; l >= 0; l = links_[static_cast<std::size_t>(l)].parent) {
    if (l == ancestor) return true;
  }
  return false;
}

RobotData::RobotData(const RobotModel& model) noexcept {
  link_pose.fill(Eigen::Isometry3d::Identity());
  joint_axis.fill(Eigen::Vector3d::UnitZ());
  joint_origin.fill(Eigen::Vector3d::Zero());
  (void)model;
}

void jointPositions(const RobotModel& model, const double* x, double* q) noexcept {
  for (int j = 0; j < model.jointCount(); ++j) {
    const RobotJoint& rj = model.joint(j);
    const double v = x[rj.actuated];
    q[j] = rj.multiplier * (std::isfinite(v) ? v : 0.0) + rj.offset;
  }
}

void forwardKinematics(const RobotModel& model, const double* x, RobotData& data) noexcept {
  jointPositions(model, x, data.q.data());
  data.link_pose[0] = Eigen::Isometry3d::Identity();
  for (int i = 1; i < model.linkCount(); ++i) {
    const RobotLink& l = model.link(i);
    Eigen::Isometry3d frame = data.link_pose[static_cast<std::size_t>(l.parent)] * l.origin;
    if (l.joint >= 0) {
      const RobotJoint& rj = model.joint(l.joint);
      const double q = data.q[static_cast<std::size_t>(l.joint)];
      data.joint_origin[static_cast<std::size_t>(l.joint)] = frame.translation();
      data.joint_axis[static_cast<std::size_t>(l.joint)] = frame.linear() * l.axis;
      if (rj.type == JointType::kPrismatic) {
        frame.translation() += frame.linear() * (l.axis * q);
      } else if (l.axis_index >= 0) {
        // About a coordinate axis k: only the other two columns turn.
        const double s = std::sin(l.axis_sign * q), c = std::cos(l.axis_sign * q);
        const int i1 = (l.axis_index + 1) % 3, i2 = (l.axis_index + 2) % 3;
        const Eigen::Vector3d c1 = frame.linear().col(i1), c2 = frame.linear().col(i2);
        frame.linear().col(i1) = c * c1 + s * c2;
        frame.linear().col(i2) = c * c2 - s * c1;
      } else {
        frame.linear() = frame.linear() * Eigen::AngleAxisd(q, l.axis).toRotationMatrix();
      }
    }
    data.link_pose[static_cast<std::size_t>(i)] = frame;
  }
}

}  // namespace hand_ik::retarget
