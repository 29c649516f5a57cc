#include "hand_ik/retarget/retargeter.hpp"

#include <algorithm>
#include <cmath>

#include "hand_ik/fabrik/fabrik.hpp"

namespace hand_ik::retarget {

namespace {
constexpr double kPi = 3.141592653589793;
/// Two joint axes count as parallel for a FABRIK chain when their sine is below this.
constexpr double kParallelSine = 1e-3;
}  // namespace

const char* toString(RetargetStatus status) noexcept {
  switch (status) {
    case RetargetStatus::kOk:
      return "ok";
    case RetargetStatus::kHold:
      return "hold";
    case RetargetStatus::kInvalid:
      return "invalid";
  }
  return "?";
}

HumanHand fromHandPose(const hand::HandPose& pose) noexcept {
  HumanHand h;
  h.palm = pose.root;
  bool finite = pose.root.matrix().allFinite();
  for (int f = 0; f < kFingers; ++f) {
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d& p =
          pose.joints[static_cast<std::size_t>(f)][static_cast<std::size_t>(k + 1)];
      h.keypoint[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] = p;
      finite = finite && p.allFinite();
    }
  }
  h.valid = finite && pose.status != hand::FrameStatus::kInvalid;
  return h;
}

/// Per-frame targets, all in the robot root link's frame.
struct Retargeter::Targets {
  std::array<Eigen::Vector3d, kFingers> tip{};
  std::array<Eigen::Vector3d, kFingers> middle{};
  std::array<double, kFingers> pinch_weight{};    ///< ω_k (0 = off)
  std::array<Eigen::Vector3d, kFingers> pinch{};  ///< u_k: p_k - p_thumb aimed at
  std::array<double, kFingers> pinch_length{};    ///< |u_k|
};

Retargeter::Retargeter(const RobotModel& robot, const Mapping& mapping)
    : robot_(robot), mapping_(mapping), data_(robot), n_(robot.actuatedCount()) {
  std::string problems;
  auto problem = [&](const std::string& p) { problems += (problems.empty() ? "" : "; ") + p; };
  tip_link_.fill(-1);
  middle_link_.fill(-1);
  bool any = false;
  for (int f = 0; f < kFingers; ++f) {
    const FingerMap& fm = mapping_.fingers[static_cast<std::size_t>(f)];
    if (!fm.present) continue;
    any = true;
    const std::string key = std::string("fingers/") + hand::fingerName(hand::fingerAt(f));
    tip_link_[static_cast<std::size_t>(f)] = robot_.linkIndex(fm.tip.link);
    if (tip_link_[static_cast<std::size_t>(f)] < 0) {
      problem("mapping " + mapping_.source + ": `" + key + "/link`: the robot has no link '" +
              fm.tip.link + "'");
    }
    if (fm.has_middle) {
      middle_link_[static_cast<std::size_t>(f)] = robot_.linkIndex(fm.middle.link);
      if (middle_link_[static_cast<std::size_t>(f)] < 0) {
        problem("mapping " + mapping_.source + ": `" + key +
                "/middle/link`: the robot has no link '" + fm.middle.link + "'");
      }
    }
  }
  if (!any) problem("mapping " + mapping_.source + ": `fingers`: no finger mapped");
  if (!problems.empty()) throw RetargetError(problems);

  pinching_.fill(false);
  if (mapping_.fingers[kThumb].present) {
    if (mapping_.pinch.fingers.empty()) {
      for (int f = 1; f < kFingers; ++f) {
        pinching_[static_cast<std::size_t>(f)] =
            mapping_.fingers[static_cast<std::size_t>(f)].present;
      }
    } else {
      for (int f : mapping_.pinch.fingers) pinching_[static_cast<std::size_t>(f)] = true;
    }
  }

  for (int f = 1; f < kFingers; ++f) {
    if (!mapping_.fingers[static_cast<std::size_t>(f)].present)
      pinching_[static_cast<std::size_t>(f)] = false;
  }
  // The variables on each mapped point's path (point 2f: finger f's tip, 2f + 1: its middle).
  std::array<std::array<bool, kMaxActuated>, 2 * kFingers> on{};
  std::array<int, kMaxActuated> fingers_of{};  // bit f: a point of finger f moves with it
  for (int i = 0; i < 2 * kFingers; ++i) {
    const int f = i / 2;
    const FingerMap& fm = mapping_.fingers[static_cast<std::size_t>(f)];
    const int link = i % 2 == 0 ? tip_link_[static_cast<std::size_t>(f)]
                                : (fm.has_middle ? middle_link_[static_cast<std::size_t>(f)] : -1);
    if (!fm.present || link < 0) continue;
    PointTerm& term = term_[static_cast<std::size_t>(i)];
    term.used = true;
    term.link = link;
    term.offset = i % 2 == 0 ? fm.tip.offset : fm.middle.offset;
    term.weight = i % 2 == 0 ? fm.tip.weight : fm.middle.weight;
    for (int l = link; l >= 0; l = robot_.link(l).parent) {
      const int j = robot_.link(l).joint;
      if (j < 0 || robot_.joint(j).multiplier == 0.0) continue;
      on[static_cast<std::size_t>(i)][static_cast<std::size_t>(robot_.joint(j).actuated)] = true;
      fingers_of[static_cast<std::size_t>(robot_.joint(j).actuated)] |= 1 << f;
    }
  }
  // Elimination order of the normal equations (docs/retargeting.md): variables of no point,
  // then each finger's own variables, finger by finger, the thumb's after the fingers' (the
  // pinch terms couple it to them), then variables several fingers share (a common motor,
  // a wrist). Only the fingers' couplings to the thumb and the shared variables then fill
  // the Cholesky factor: its profile (env_) stays the matrix's.
  {
    auto rank = [&](int v) {
      const int m = fingers_of[static_cast<std::size_t>(v)];
      if (m == 0) return 0;
      if ((m & (m - 1)) != 0) return 2 * kFingers + 1;  // several fingers
      const int f = __builtin_ctz(static_cast<unsigned>(m));
      return f == kThumb ? kFingers + 1 : f + 1;
    };
    for (int v = 0; v < n_; ++v) order_[static_cast<std::size_t>(v)] = v;
    std::stable_sort(order_.begin(), order_.begin() + n_,
                     [&](int u, int v) { return rank(u) < rank(v); });
    for (int p = 0; p < n_; ++p)
      pos_[static_cast<std::size_t>(order_[static_cast<std::size_t>(p)])] = p;
  }
  // Each point's variables in elimination order, and the slot of every path joint's.
  for (int i = 0; i < 2 * kFingers; ++i) {
    PointTerm& term = term_[static_cast<std::size_t>(i)];
    if (!term.used) continue;
    std::array<int, kMaxActuated> slot_of{};
    term.nv = 0;
    for (int p = 0; p < n_; ++p) {
      const int v = order_[static_cast<std::size_t>(p)];
      if (!on[static_cast<std::size_t>(i)][static_cast<std::size_t>(v)]) continue;
      slot_of[static_cast<std::size_t>(v)] = term.nv;
      term.var[static_cast<std::size_t>(term.nv)] = v;
      term.pos[static_cast<std::size_t>(term.nv)] = p;
      ++term.nv;
    }
    term.nj = 0;
    for (int l = term.link; l >= 0; l = robot_.link(l).parent) {
      const int j = robot_.link(l).joint;
      if (j < 0 || robot_.joint(j).multiplier == 0.0) continue;
      term.joint[static_cast<std::size_t>(term.nj)] = j;
      term.slot[static_cast<std::size_t>(term.nj)] =
          slot_of[static_cast<std::size_t>(robot_.joint(j).actuated)];
      ++term.nj;
    }
  }
  // Pinch blocks: the union of the thumb tip's and the finger tip's variables.
  for (int f = 1; f < kFingers; ++f) {
    if (!pinching_[static_cast<std::size_t>(f)]) continue;
    const PointTerm& tf = term_[static_cast<std::size_t>(2 * f)];
    const PointTerm& tt = term_[0];
    PinchTerm& pt = pinch_term_[static_cast<std::size_t>(f)];
    pt.nv = 0;
    int i = 0, k = 0;  // merge the two lists (both in elimination order)
    while (i < tf.nv || k < tt.nv) {
      const int pf = i < tf.nv ? tf.pos[static_cast<std::size_t>(i)] : kMaxActuated;
      const int pk = k < tt.nv ? tt.pos[static_cast<std::size_t>(k)] : kMaxActuated;
      const int p = std::min(pf, pk);
      if (pf == p) pt.finger_slot[static_cast<std::size_t>(i++)] = pt.nv;
      if (pk == p) pt.thumb_slot[static_cast<std::size_t>(k++)] = pt.nv;
      pt.var[static_cast<std::size_t>(pt.nv)] = order_[static_cast<std::size_t>(p)];
      pt.pos[static_cast<std::size_t>(pt.nv)] = p;
      ++pt.nv;
    }
  }
  // The profile: env_[p] is the first column of row p that any term (every pinch on) fills.
  for (int p = 0; p < n_; ++p) env_[static_cast<std::size_t>(p)] = p;
  auto spread = [&](int nv, const std::array<int, kMaxActuated>& pos) {
    for (int a = 0; a < nv; ++a) {
      int& e = env_[static_cast<std::size_t>(pos[static_cast<std::size_t>(a)])];
      e = std::min(e, pos[0]);
    }
  };
  for (const PointTerm& term : term_) {
    if (term.used) spread(term.nv, term.pos);
  }
  for (int f = 1; f < kFingers; ++f) {
    if (pinching_[static_cast<std::size_t>(f)])
      spread(pinch_term_[static_cast<std::size_t>(f)].nv,
             pinch_term_[static_cast<std::size_t>(f)].pos);
  }
  // depends_[link][a]: actuated variable a moves link.
  for (int l = 0; l < robot_.linkCount(); ++l) {
    depends_[static_cast<std::size_t>(l)].fill(false);
    for (int p = l; p >= 0; p = robot_.link(p).parent) {
      const int j = robot_.link(p).joint;
      if (j >= 0 && robot_.joint(j).multiplier != 0.0) {
        depends_[static_cast<std::size_t>(l)][static_cast<std::size_t>(robot_.joint(j).actuated)] =
            true;
      }
    }
  }

  // FABRIK chains: the longest run of path joints ending at the tip link's last movable
  // joint that are revolute, actuated, parallel, and move no other finger's mapped point.
  forwardKinematics(robot_, x_.data(), data_);
  for (int f = 0; f < kFingers; ++f) {
    ChainData& c = chain_[static_cast<std::size_t>(f)];
    const int tl = tip_link_[static_cast<std::size_t>(f)];
    if (tl < 0) continue;
    std::array<int, kMaxRobotJoints> path{};
    int count = 0;
    for (int p = tl; p >= 0; p = robot_.link(p).parent) {
      if (robot_.link(p).joint >= 0) path[static_cast<std::size_t>(count++)] = robot_.link(p).joint;
    }
    // path[0] is the last joint (nearest the tip).
    int run = 0;
    for (int i = 0; i < count && run < static_cast<int>(c.joint.size()); ++i) {
      const RobotJoint& rj = robot_.joint(path[static_cast<std::size_t>(i)]);
      if (!rj.is_actuated || rj.type != JointType::kRevolute) break;
      const Eigen::Vector3d& a0 = data_.joint_axis[static_cast<std::size_t>(path[0])];
      if (a0.cross(data_.joint_axis[static_cast<std::size_t>(path[static_cast<std::size_t>(i)])])
              .norm() > kParallelSine)
        break;
      bool exclusive = true;
      for (int g = 0; g < kFingers; ++g) {
        if (g == f) continue;
        for (int l :
             {tip_link_[static_cast<std::size_t>(g)], middle_link_[static_cast<std::size_t>(g)]}) {
          if (l >= 0 &&
              depends_[static_cast<std::size_t>(l)][static_cast<std::size_t>(rj.actuated)])
            exclusive = false;
        }
      }
      if (!exclusive) break;
      ++run;
    }
    if (run == 0) continue;
    c.count = run;
    for (int i = 0; i < run; ++i)
      c.joint[static_cast<std::size_t>(i)] = path[static_cast<std::size_t>(run - 1 - i)];
    // At x = 0: the chain's points in the plane through the tip normal to the axis.
    const FingerMap& fm = mapping_.fingers[static_cast<std::size_t>(f)];
    const Eigen::Vector3d tip = data_.link_pose[static_cast<std::size_t>(tl)] * fm.tip.offset;
    const Eigen::Vector3d axis =
        data_.joint_axis[static_cast<std::size_t>(c.joint[0])].normalized();
    std::vector<fabrik::Vec3> pts;
    for (int i = 0; i < run; ++i) {
      const Eigen::Vector3d& o =
          data_.joint_origin[static_cast<std::size_t>(c.joint[static_cast<std::size_t>(i)])];
      pts.push_back(o + axis * axis.dot(tip - o));
    }
    pts.push_back(tip);
    bool ok = true;
    for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
      if ((pts[i + 1] - pts[i]).norm() < 1e-6) ok = false;  // coincident joints in the plane
    }
    if (!ok) continue;
    c.chain = fabrik::Chain(pts);
    if (!c.chain.setHingeAxes(axis) || !c.chain.setReferenceDirection(pts[1] - pts[0])) continue;
    for (int i = 0; i < run; ++i) {
      // Hinges set with full range first so flexionAngle measures the rest geometry.
      c.chain.setHinge(i, fabrik::HingeLimit{axis, -kPi, kPi});
    }
    for (int i = 0; i < run && ok; ++i) {
      const int j = c.joint[static_cast<std::size_t>(i)];
      const RobotJoint& rj = robot_.joint(j);
      const double sign =
          data_.joint_axis[static_cast<std::size_t>(j)].dot(axis) > 0.0 ? 1.0 : -1.0;
      const double delta = c.chain.flexionAngle(i);  // q = 0 here
      double lo = sign * robot_.actuatedLower(rj.actuated) + delta;
      double hi = sign * robot_.actuatedUpper(rj.actuated) + delta;
      if (lo > hi) std::swap(lo, hi);
      if (!(lo >= -kPi && hi <= kPi)) {
        ok = false;  // a range FABRIK's hinge cannot hold without wrapping: Gauss-Newton only
        break;
      }
      c.sign[static_cast<std::size_t>(i)] = sign;
      c.delta[static_cast<std::size_t>(i)] = delta;
      c.chain.setHinge(i, fabrik::HingeLimit{axis, lo, hi});
    }
    c.usable = ok;
  }
  reset();
}

void Retargeter::reset() noexcept {
  for (int a = 0; a < n_; ++a) {
    const double lo = robot_.actuatedLower(a), hi = robot_.actuatedUpper(a);
    double mid = 0.0;
    if (std::isfinite(lo) && std::isfinite(hi)) {
      mid = 0.5 * (lo + hi);
    } else if (std::isfinite(lo)) {
      mid = std::max(lo, 0.0);
    } else if (std::isfinite(hi)) {
      mid = std::min(hi, 0.0);
    }
    x_[static_cast<std::size_t>(a)] = mid;
  }
  have_prev_ = false;
  result_ = RetargetResult{};
  result_.status = RetargetStatus::kInvalid;
  for (int a = 0; a < n_; ++a)
    result_.x[static_cast<std::size_t>(a)] = x_[static_cast<std::size_t>(a)];
  jointPositions(robot_, result_.x.data(), result_.q.data());
}

void Retargeter::computeTargets(const HumanHand& human, Targets& t) const noexcept {
  const Eigen::Isometry3d& P = mapping_.palm;
  const Eigen::Matrix3d Rh = human.palm.linear().transpose();
  const Eigen::Vector3d wrist = human.palm.translation();
  const double s = mapping_.scale;
  const auto& kp = human.keypoint;
  for (int f = 0; f < kFingers; ++f) {
    const FingerMap& fm = mapping_.fingers[static_cast<std::size_t>(f)];
    if (!fm.present) continue;
    const auto& k = kp[static_cast<std::size_t>(f)];
    t.tip[static_cast<std::size_t>(f)] =
        P * (s * (Rh * (k[static_cast<std::size_t>(fm.tip.keypoint)] - wrist)));
    if (fm.has_middle) {
      t.middle[static_cast<std::size_t>(f)] =
          P * (s * (Rh * (k[static_cast<std::size_t>(fm.middle.keypoint)] - wrist)));
    }
  }
  const PinchParams& pp = mapping_.pinch;
  const Eigen::Vector3d thumb_tip =
      kp[kThumb][static_cast<std::size_t>(mapping_.fingers[kThumb].tip.keypoint)];
  for (int f = 1; f < kFingers; ++f) {
    t.pinch_weight[static_cast<std::size_t>(f)] = 0.0;
    if (!pinching_[static_cast<std::size_t>(f)]) continue;
    const Eigen::Vector3d d_world =
        kp[static_cast<std::size_t>(f)]
          [static_cast<std::size_t>(mapping_.fingers[static_cast<std::size_t>(f)].tip.keypoint)] -
        thumb_tip;
    const double d = d_world.norm();
    if (!(d < pp.release_distance)) continue;
    const double a = std::clamp(
        (d - pp.contact_distance) / (pp.release_distance - pp.contact_distance), 0.0, 1.0);
    t.pinch_weight[static_cast<std::size_t>(f)] = pp.weight * (1.0 - a);
    const double length = pp.robot_distance + (s * pp.release_distance - pp.robot_distance) * a;
    const Eigen::Vector3d dir =
        d > 1e-9 ? Eigen::Vector3d(P.linear() * (Rh * d_world) / d) : Eigen::Vector3d::Zero();
    t.pinch[static_cast<std::size_t>(f)] = dir * length;
    t.pinch_length[static_cast<std::size_t>(f)] = length;
  }
}

double Retargeter::evaluate(const Targets& t, const double* x, const double* previous) noexcept {
  forwardKinematics(robot_, x, data_);
  double e = 0.0;
  for (int i = 0; i < 2 * kFingers; ++i) {
    const PointTerm& term = term_[static_cast<std::size_t>(i)];
    if (!term.used) continue;
    const Eigen::Vector3d p = data_.link_pose[static_cast<std::size_t>(term.link)] * term.offset;
    point_[static_cast<std::size_t>(i)] = p;
    const Eigen::Vector3d& target = i % 2 == 0 ? t.tip[static_cast<std::size_t>(i / 2)]
                                               : t.middle[static_cast<std::size_t>(i / 2)];
    e += term.weight * (p - target).squaredNorm();
  }
  for (int f = 1; f < kFingers; ++f) {
    const double wp = t.pinch_weight[static_cast<std::size_t>(f)];
    if (!(wp > 0.0)) continue;
    e += wp * ((point_[static_cast<std::size_t>(2 * f)] - point_[0]) -
               t.pinch[static_cast<std::size_t>(f)])
                  .squaredNorm();
  }
  if (previous != nullptr && mapping_.solver.continuity > 0.0) {
    double d2 = 0.0;
    for (int a = 0; a < n_; ++a) d2 += (x[a] - previous[a]) * (x[a] - previous[a]);
    e += mapping_.solver.continuity * mapping_.solver.continuity * d2;
  }
  return e;
}

void Retargeter::linearize(const Targets& t, const double* x, const double* previous) noexcept {
  H_.topLeftCorner(n_, n_).setZero();
  g_.head(n_).setZero();
  // H += w JᵀJ, g += w Jᵀr for one 3-row block with compact columns on `var`; H in
  // elimination order (pos ascending: H(pos[a], pos[b]) with b <= a is the lower triangle).
  auto accumulate = [&](const Eigen::Matrix<double, 3, kMaxActuated>& J, int nv, const int* var,
                        const int* pos, const Eigen::Vector3d& r, double w) {
    for (int a = 0; a < nv; ++a) {
      const Eigen::Vector3d wj = w * J.col(a);
      g_[var[a]] += wj.dot(r);
      for (int b = 0; b <= a; ++b) H_(pos[a], pos[b]) += wj.dot(J.col(b));
    }
  };
  for (int i = 0; i < 2 * kFingers; ++i) {
    const PointTerm& term = term_[static_cast<std::size_t>(i)];
    if (!term.used) continue;
    const Eigen::Vector3d& p = point_[static_cast<std::size_t>(i)];
    Eigen::Matrix<double, 3, kMaxActuated>& J = point_jacobian_[static_cast<std::size_t>(i)];
    J.leftCols(term.nv).setZero();
    // ∂p/∂x_a = Σ_j m_j a_j × (p − o_j) over the path's joints j of variable a.
    for (int k = 0; k < term.nj; ++k) {
      const int j = term.joint[static_cast<std::size_t>(k)];
      const RobotJoint& rj = robot_.joint(j);
      const Eigen::Vector3d& axis = data_.joint_axis[static_cast<std::size_t>(j)];
      const Eigen::Vector3d col =
          rj.type == JointType::kPrismatic
              ? axis
              : Eigen::Vector3d(axis.cross(p - data_.joint_origin[static_cast<std::size_t>(j)]));
      J.col(term.slot[static_cast<std::size_t>(k)]) += rj.multiplier * col;
    }
    const Eigen::Vector3d& target = i % 2 == 0 ? t.tip[static_cast<std::size_t>(i / 2)]
                                               : t.middle[static_cast<std::size_t>(i / 2)];
    accumulate(J, term.nv, term.var.data(), term.pos.data(), p - target, term.weight);
  }
  for (int f = 1; f < kFingers; ++f) {
    const double wp = t.pinch_weight[static_cast<std::size_t>(f)];
    if (!(wp > 0.0)) continue;
    const PinchTerm& pt = pinch_term_[static_cast<std::size_t>(f)];
    const PointTerm& tf = term_[static_cast<std::size_t>(2 * f)];
    const PointTerm& tt = term_[0];
    Eigen::Matrix<double, 3, kMaxActuated> J;
    J.leftCols(pt.nv).setZero();
    for (int a = 0; a < tf.nv; ++a)
      J.col(pt.finger_slot[static_cast<std::size_t>(a)]) +=
          point_jacobian_[static_cast<std::size_t>(2 * f)].col(a);
    for (int a = 0; a < tt.nv; ++a)
      J.col(pt.thumb_slot[static_cast<std::size_t>(a)]) -= point_jacobian_[0].col(a);
    const Eigen::Vector3d r = (point_[static_cast<std::size_t>(2 * f)] - point_[0]) -
                              t.pinch[static_cast<std::size_t>(f)];
    accumulate(J, pt.nv, pt.var.data(), pt.pos.data(), r, wp);
  }
  if (previous != nullptr && mapping_.solver.continuity > 0.0) {
    const double c2 = mapping_.solver.continuity * mapping_.solver.continuity;
    for (int a = 0; a < n_; ++a) {
      H_(pos_[static_cast<std::size_t>(a)], pos_[static_cast<std::size_t>(a)]) += c2;
      g_[a] += c2 * (x[a] - previous[a]);
    }
  }
}

double Retargeter::objective(const HumanHand& human, const double* x,
                             const double* previous) noexcept {
  Targets t;
  computeTargets(human, t);
  return evaluate(t, x, previous);
}

double Retargeter::objectiveAndGradient(const HumanHand& human, const double* x,
                                        const double* previous, double* gradient) noexcept {
  Targets t;
  computeTargets(human, t);
  const double e = evaluate(t, x, previous);
  linearize(t, x, previous);
  for (int a = 0; a < n_; ++a) gradient[a] = 2.0 * g_[a];  // dE/dx = 2 Jᵀr
  return e;
}

bool Retargeter::fabrikStage(const Targets& t, bool cold) noexcept {
  bool changed = false;
  const Eigen::Vector3d thumb_now =
      mapping_.fingers[kThumb].present
          ? Eigen::Vector3d(data_.link_pose[static_cast<std::size_t>(tip_link_[kThumb])] *
                            mapping_.fingers[kThumb].tip.offset)
          : Eigen::Vector3d::Zero();
  fabrik::StopRules rules;
  rules.max_iterations = mapping_.solver.fabrik_iterations;
  rules.stall_restarts = 0;
  rules.tolerance = 1e-5;
  for (int f = 0; f < kFingers; ++f) {
    ChainData& c = chain_[static_cast<std::size_t>(f)];
    if (!c.usable) continue;
    const FingerMap& fm = mapping_.fingers[static_cast<std::size_t>(f)];
    const Eigen::Vector3d tip =
        data_.link_pose[static_cast<std::size_t>(tip_link_[static_cast<std::size_t>(f)])] *
        fm.tip.offset;
    // The per-tip stationary point with the other tips held: vector target blended with
    // the pinch targets relative to the other tips' current places.
    Eigen::Vector3d target = fm.tip.weight * t.tip[static_cast<std::size_t>(f)];
    double w = fm.tip.weight;
    if (f == kThumb) {
      for (int k = 1; k < kFingers; ++k) {
        const double wp = t.pinch_weight[static_cast<std::size_t>(k)];
        if (!(wp > 0.0)) continue;
        const Eigen::Vector3d pk =
            data_.link_pose[static_cast<std::size_t>(tip_link_[static_cast<std::size_t>(k)])] *
            mapping_.fingers[static_cast<std::size_t>(k)].tip.offset;
        target += wp * (pk - t.pinch[static_cast<std::size_t>(k)]);
        w += wp;
      }
    } else if (t.pinch_weight[static_cast<std::size_t>(f)] > 0.0) {
      const double wp = t.pinch_weight[static_cast<std::size_t>(f)];
      target += wp * (thumb_now + t.pinch[static_cast<std::size_t>(f)]);
      w += wp;
    }
    if (!(w > 0.0)) continue;
    target /= w;
    // FABRIK for large moves only: on a cold start with the tip far from its target, or
    // when the target moved further than fabrik_distance since the last solve (a jump, a
    // reacquisition after held frames). Otherwise the last solution is the warm start and
    // the Gauss-Newton step converges faster than FABRIK's linear rate; a tip that stays
    // far from a target it cannot reach gains nothing from FABRIK either.
    Eigen::Vector3d& last = last_fabrik_target_[static_cast<std::size_t>(f)];
    const double moved = cold ? (target - tip).norm() : (target - last).norm();
    last = target;
    if (moved <= mapping_.solver.fabrik_distance) continue;

    // The chain in the plane through the tip perpendicular to the (common) hinge axis.
    const int j0 = c.joint[0];
    const Eigen::Vector3d axis = data_.joint_axis[static_cast<std::size_t>(j0)].normalized();
    std::array<fabrik::Vec3, 9> pts{};
    const int n = c.count + 1;
    for (int i = 0; i < c.count; ++i) {
      const Eigen::Vector3d& o =
          data_.joint_origin[static_cast<std::size_t>(c.joint[static_cast<std::size_t>(i)])];
      pts[static_cast<std::size_t>(i)] = o + axis * axis.dot(tip - o);
    }
    pts[static_cast<std::size_t>(c.count)] = tip;
    fabrik::Chain& chain = chain_[static_cast<std::size_t>(f)].chain;
    // Parent direction of bone 0: the bone's direction at q = 0 of the first joint, i.e.
    // the current bone turned back by the first joint's q about the axis.
    const double q0 = data_.q[static_cast<std::size_t>(j0)];
    const double s0 = c.sign[0];
    const Eigen::Vector3d ref = Eigen::AngleAxisd(-s0 * q0, axis) * (pts[1] - pts[0]);
    if (!chain.setPose(pts.data(), n) || !chain.setHingeAxes(axis) ||
        !chain.setReferenceDirection(ref)) {
      continue;
    }
    const Eigen::Vector3d planar_target = target - axis * axis.dot(target - tip);
    (void)fabrik::solve(chain, planar_target, rules);
    for (int i = 0; i < c.count; ++i) {
      const int j = c.joint[static_cast<std::size_t>(i)];
      const RobotJoint& rj = robot_.joint(j);
      const double q = c.sign[static_cast<std::size_t>(i)] *
                       (chain.flexionAngle(i) - c.delta[static_cast<std::size_t>(i)]);
      x_[static_cast<std::size_t>(rj.actuated)] =
          std::clamp(q, robot_.actuatedLower(rj.actuated), robot_.actuatedUpper(rj.actuated));
    }
    changed = true;
  }
  return changed;
}

const RetargetResult& Retargeter::update(const HumanHand& human) noexcept {
  bool finite = human.palm.matrix().allFinite();
  for (const auto& finger : human.keypoint) {
    for (const auto& p : finger) finite = finite && p.allFinite();
  }
  if (!human.valid || !finite) {
    result_.status = have_prev_ ? RetargetStatus::kHold : RetargetStatus::kInvalid;
    result_.iterations = 0;
    return result_;
  }
  Targets t;
  computeTargets(human, t);
  for (int a = 0; a < n_; ++a) {
    x_[static_cast<std::size_t>(a)] = std::clamp(x_[static_cast<std::size_t>(a)],
                                                 robot_.actuatedLower(a), robot_.actuatedUpper(a));
  }
  if (have_prev_) {
    prev_ = x_;
  }
  const double* previous = have_prev_ ? prev_.data() : nullptr;
  double e = evaluate(t, x_.data(), previous);
  if (mapping_.solver.use_fabrik && fabrikStage(t, previous == nullptr))
    e = evaluate(t, x_.data(), previous);
  bool data_at_x = true;  // data_ and point_ are at x_ (false after a rejected trial)

  // Projected Levenberg-Marquardt over the actuated variables, the normal equations in
  // elimination order (place p holds variable order_[p]).
  std::array<double, kMaxActuated> trial{}, rhs{}, dx{}, inv_diag{};
  linearize(t, x_.data(), previous);
  double mu = mapping_.solver.damping;
  int it = 0;
  const int max_it = previous != nullptr ? mapping_.solver.max_iterations
                                         : std::max(mapping_.solver.max_iterations,
                                                    mapping_.solver.cold_start_iterations);
  for (; it < max_it; ++it) {
    // (H + mu I) dx = -g with the variables at a bound whose gradient points outwards held
    // (their row and column on the identity): positive definite for mu > 0.
    for (int p = 0; p < n_; ++p) {
      const int a = order_[static_cast<std::size_t>(p)];
      const double v = x_[static_cast<std::size_t>(a)];
      const bool held = (v <= robot_.actuatedLower(a) && g_[a] > 0.0) ||
                        (v >= robot_.actuatedUpper(a) && g_[a] < 0.0);
      const int e0 = env_[static_cast<std::size_t>(p)];
      for (int q = e0; q < p; ++q) L_(p, q) = H_(p, q);
      L_(p, p) = held ? 1.0 : H_(p, p) + mu;
      rhs[static_cast<std::size_t>(p)] = held ? 0.0 : -g_[a];
      held_[static_cast<std::size_t>(p)] = held;
    }
    for (int p = 0; p < n_; ++p) {
      const int e0 = env_[static_cast<std::size_t>(p)];
      for (int q = e0; q < p; ++q) {
        if (held_[static_cast<std::size_t>(p)] || held_[static_cast<std::size_t>(q)])
          L_(p, q) = 0.0;
      }
    }
    // Profile Cholesky L Lᵀ = A: row p of L starts at env_[p], as A's (no fill before it).
    bool factored = true;
    for (int p = 0; p < n_ && factored; ++p) {
      const int ep = env_[static_cast<std::size_t>(p)];
      for (int q = ep; q < p; ++q) {
        const int k0 = std::max(ep, env_[static_cast<std::size_t>(q)]);
        double sum = L_(p, q);
        for (int k = k0; k < q; ++k) sum -= L_(p, k) * L_(q, k);
        L_(p, q) = sum * inv_diag[static_cast<std::size_t>(q)];
      }
      double d = L_(p, p);
      for (int k = ep; k < p; ++k) d -= L_(p, k) * L_(p, k);
      factored = d > 0.0 && std::isfinite(d);
      L_(p, p) = factored ? std::sqrt(d) : 1.0;
      inv_diag[static_cast<std::size_t>(p)] = 1.0 / L_(p, p);
    }
    if (factored) {
      for (int p = 0; p < n_; ++p) {  // L y = rhs
        double sum = rhs[static_cast<std::size_t>(p)];
        for (int k = env_[static_cast<std::size_t>(p)]; k < p; ++k)
          sum -= L_(p, k) * rhs[static_cast<std::size_t>(k)];
        rhs[static_cast<std::size_t>(p)] = sum * inv_diag[static_cast<std::size_t>(p)];
      }
      for (int p = n_ - 1; p >= 0; --p) {  // Lᵀ dx = y
        const double v = rhs[static_cast<std::size_t>(p)] * inv_diag[static_cast<std::size_t>(p)];
        rhs[static_cast<std::size_t>(p)] = v;
        for (int k = env_[static_cast<std::size_t>(p)]; k < p; ++k)
          rhs[static_cast<std::size_t>(k)] -= L_(p, k) * v;
      }
    }
    for (int p = 0; p < n_; ++p) {
      dx[static_cast<std::size_t>(order_[static_cast<std::size_t>(p)])] =
          factored ? rhs[static_cast<std::size_t>(p)] : 0.0;
    }
    double step = 0.0;
    for (int a = 0; a < n_; ++a) {
      const double v =
          std::isfinite(dx[static_cast<std::size_t>(a)]) ? dx[static_cast<std::size_t>(a)] : 0.0;
      trial[static_cast<std::size_t>(a)] = std::clamp(
          x_[static_cast<std::size_t>(a)] + v, robot_.actuatedLower(a), robot_.actuatedUpper(a));
      step = std::max(
          step, std::abs(trial[static_cast<std::size_t>(a)] - x_[static_cast<std::size_t>(a)]));
    }
    const double e_new = evaluate(t, trial.data(), previous);
    if (e_new <= e) {
      x_ = trial;
      e = e_new;
      data_at_x = true;
      mu = std::max(mu * 0.1, 1e-12);
      if (step < mapping_.solver.step_tolerance) {
        ++it;
        break;
      }
      if (it + 1 < max_it) linearize(t, x_.data(), previous);
    } else {
      data_at_x = false;
      mu *= 10.0;
      if (mu > 1e6) {
        ++it;
        break;
      }
      if (step < mapping_.solver.step_tolerance) {
        ++it;
        break;
      }
    }
  }
  // After a rejected last trial data_ holds it: back to the solution for the output.
  if (!data_at_x) e = evaluate(t, x_.data(), previous);
  if (!std::isfinite(e)) {
    // Cannot happen with finite input and bounds; never publish it: hold the last frame.
    x_ = have_prev_ ? prev_ : x_;
    result_.status = have_prev_ ? RetargetStatus::kHold : RetargetStatus::kInvalid;
    return result_;
  }
  result_.iterations = it;
  result_.objective = e;
  have_prev_ = true;
  result_.status = RetargetStatus::kOk;
  fillResult(t);
  return result_;
}

void Retargeter::fillResult(const Targets& t) noexcept {
  for (int a = 0; a < n_; ++a)
    result_.x[static_cast<std::size_t>(a)] = x_[static_cast<std::size_t>(a)];
  for (int j = 0; j < robot_.jointCount(); ++j)
    result_.q[static_cast<std::size_t>(j)] = data_.q[static_cast<std::size_t>(j)];
  const Eigen::Isometry3d palm_inv = mapping_.palm.inverse();
  for (int f = 0; f < kFingers; ++f) {
    result_.finger_error[static_cast<std::size_t>(f)] = -1.0;
    result_.pinch_error[static_cast<std::size_t>(f)] = -1.0;
    result_.robot_pinch_distance[static_cast<std::size_t>(f)] = -1.0;
    const FingerMap& fm = mapping_.fingers[static_cast<std::size_t>(f)];
    if (!fm.present) continue;
    const Eigen::Vector3d p =
        data_.link_pose[static_cast<std::size_t>(tip_link_[static_cast<std::size_t>(f)])] *
        fm.tip.offset;
    result_.finger_error[static_cast<std::size_t>(f)] =
        (p - t.tip[static_cast<std::size_t>(f)]).norm();
    result_.tip[static_cast<std::size_t>(f)] = palm_inv * p;
    result_.target[static_cast<std::size_t>(f)] = palm_inv * t.tip[static_cast<std::size_t>(f)];
  }
  if (mapping_.fingers[kThumb].present) {
    const Eigen::Vector3d pt = data_.link_pose[static_cast<std::size_t>(tip_link_[kThumb])] *
                               mapping_.fingers[kThumb].tip.offset;
    for (int f = 1; f < kFingers; ++f) {
      const FingerMap& fm = mapping_.fingers[static_cast<std::size_t>(f)];
      if (!fm.present) continue;
      const Eigen::Vector3d pf =
          data_.link_pose[static_cast<std::size_t>(tip_link_[static_cast<std::size_t>(f)])] *
          fm.tip.offset;
      const double d = (pf - pt).norm();
      result_.robot_pinch_distance[static_cast<std::size_t>(f)] = d;
      if (t.pinch_weight[static_cast<std::size_t>(f)] > 0.0) {
        result_.pinch_error[static_cast<std::size_t>(f)] =
            d - t.pinch_length[static_cast<std::size_t>(f)];
      }
    }
  }
  result_.saturated = 0;
  result_.saturated_count = 0;
  for (int a = 0; a < n_; ++a) {
    const double v = x_[static_cast<std::size_t>(a)];
    if (v <= robot_.actuatedLower(a) || v >= robot_.actuatedUpper(a)) {
      result_.saturated |= (1u << static_cast<unsigned>(a));
      ++result_.saturated_count;
    }
  }
}

}  // namespace hand_ik::retarget
