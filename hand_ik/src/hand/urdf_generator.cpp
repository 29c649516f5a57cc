#include "hand_ik/hand/urdf_generator.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include <Eigen/Geometry>

namespace hand_ik::hand {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double deg(double d) {
  return d * kPi / 180.0;
}

/// Anthropometric proportions, per finger (thumb..little). docs/hand_model.md cites them.
struct Proportions {
  /// Bone lengths as fractions of hand length (Buchholz, Armstrong & Goldstein 1992,
  /// Table 3): thumb metacarpal/proximal/distal; fingers proximal/middle/distal phalanx.
  double bone[3];
  /// Finger root in hand_root: x as a fraction of hand length, y of hand breadth,
  /// z of hand breadth (palmar < 0). Middle MCP at x = 1 - (its phalanges), y = 0.
  double root_x, root_y, root_z;
  /// Rest orientation (deg): roll, pitch (palmar > 0), yaw (radial > 0).
  double roll, pitch, yaw;
  /// Visual radius of the proximal bone as a fraction of hand breadth.
  double radius;
  /// Limits (deg), FingerJoint order.
  double lower[4], upper[4];
};

// clang-format off
constexpr Proportions kProportions[kFingers] = {
  // thumb: CMC palmar to the MCP plane, pointing radially and palmar, pronated.
  {{0.251, 0.196, 0.158}, 0.120,  0.220, -0.140, -57.0, 15.0, 35.0, 0.125,
   {-20.0, -20.0, -10.0, -15.0}, {45.0, 50.0, 55.0, 80.0}},
  {{0.245, 0.143, 0.097}, 0.430,  0.260,  0.000,   0.0,  0.0,  6.0, 0.105,
   {-15.0, -30.0,   0.0, -10.0}, {20.0, 90.0, 105.0, 85.0}},
  {{0.266, 0.170, 0.108}, 0.456,  0.000,  0.000,   0.0,  0.0,  0.0, 0.110,
   {-15.0, -30.0,   0.0, -10.0}, {15.0, 90.0, 105.0, 85.0}},
  {{0.244, 0.165, 0.107}, 0.436, -0.220,  0.000,   0.0,  0.0, -5.0, 0.100,
   {-20.0, -30.0,   0.0, -10.0}, {15.0, 90.0, 105.0, 85.0}},
  {{0.204, 0.117, 0.093}, 0.395, -0.420,  0.000,   0.0,  0.0, -11.0, 0.090,
   {-30.0, -30.0,   0.0, -10.0}, {15.0, 90.0, 105.0, 85.0}},
};
// clang-format on

/// Radii of intermediate and distal bones relative to the proximal one.
constexpr double kRadiusTaper[3] = {1.0, 0.88, 0.78};
/// Marker placement on the skin (m): markers are spheres glued to the skin; their centres sit
/// this far dorsal of the bone axis (half the digit's thickness plus the marker radius).
constexpr double kTipMarkerDorsal = 0.009;   // over the nail
constexpr double kTipMarkerSetback = 0.006;  // proximal of the fingertip
constexpr double kMiddleMarkerDorsal = 0.012;
constexpr double kMiddleMarkerAlongBone = 0.75;  // fraction of the proximal phalanx
constexpr double kPalmMarkerDorsal = 0.016;      // over the back of the hand

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6f", v + 0.0);
  std::string s(buf);
  if (s == "-0.000000") s = "0.000000";
  return s;
}
std::string vec(double x, double y, double z) {
  return num(x) + " " + num(y) + " " + num(z);
}
std::string vec(const Eigen::Vector3d& v) {
  return vec(v.x(), v.y(), v.z());
}

/// Mirror of a right-hand quantity for the given side: M = diag(1, -1, 1).
Eigen::Vector3d mirrorPoint(const Eigen::Vector3d& p, Side side) {
  return side == Side::kRight ? p : Eigen::Vector3d(p.x(), -p.y(), p.z());
}
/// M R M for R = rpy(r, p, y): rpy(-r, p, -y).
Eigen::Vector3d mirrorRpy(const Eigen::Vector3d& rpy, Side side) {
  return side == Side::kRight ? rpy : Eigen::Vector3d(-rpy.x(), rpy.y(), -rpy.z());
}
/// A joint axis in its (mirrored) frame so that the same angle is the mirrored motion: -M a.
Eigen::Vector3d mirrorAxis(const Eigen::Vector3d& a, Side side) {
  return side == Side::kRight ? a : Eigen::Vector3d(-a.x(), a.y(), -a.z());
}

/// rpy that turns a URDF cylinder (along z) to point along direction d.
Eigen::Vector3d cylinderRpyAlong(const Eigen::Vector3d& d) {
  const Eigen::Vector3d u = d.normalized();
  // R = Rz(yaw) Ry(pitch): R z = (cos(yaw) sin(pitch), sin(yaw) sin(pitch), cos(pitch)).
  const double pitch = std::acos(std::max(-1.0, std::min(1.0, u.z())));
  const double yaw = std::atan2(u.y(), u.x());
  return {0.0, pitch, yaw};
}

class Writer {
 public:
  explicit Writer(Side side) : side_(side) {}

  void link(const std::string& name, const std::string& visuals) {
    out_ << "  <link name=\"" << name << "\">\n" << visuals << "  </link>\n";
  }
  void joint(const std::string& name, const std::string& type, const std::string& parent,
             const std::string& child, const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy,
             const Eigen::Vector3d* axis = nullptr, double lower = 0.0, double upper = 0.0) {
    out_ << "  <joint name=\"" << name << "\" type=\"" << type << "\">\n"
         << "    <parent link=\"" << parent << "\"/>\n"
         << "    <child link=\"" << child << "\"/>\n"
         << "    <origin xyz=\"" << vec(mirrorPoint(xyz, side_)) << "\" rpy=\""
         << vec(mirrorRpy(rpy, side_)) << "\"/>\n";
    if (axis != nullptr) {
      out_ << "    <axis xyz=\"" << vec(mirrorAxis(*axis, side_)) << "\"/>\n"
           << "    <limit lower=\"" << num(lower) << "\" upper=\"" << num(upper)
           << "\" effort=\"1.0\" velocity=\"10.0\"/>\n";
    }
    out_ << "  </joint>\n";
  }
  /// Visual: a sphere at p (link frame, right-hand geometry).
  std::string sphere(const Eigen::Vector3d& p, double r, const std::string& material) const {
    return "    <visual>\n      <origin xyz=\"" + vec(mirrorPoint(p, side_)) +
           "\" rpy=\"0 0 0\"/>\n      <geometry><sphere radius=\"" + num(r) +
           "\"/></geometry>\n      <material name=\"" + material + "\"/>\n    </visual>\n";
  }
  /// Visual capsule from a to b (link frame): a cylinder and two spheres.
  std::string capsule(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r,
                      const std::string& material) const {
    const Eigen::Vector3d ma = mirrorPoint(a, side_);
    const Eigen::Vector3d mb = mirrorPoint(b, side_);
    const Eigen::Vector3d mid = 0.5 * (ma + mb);
    return "    <visual>\n      <origin xyz=\"" + vec(mid) + "\" rpy=\"" +
           vec(cylinderRpyAlong(mb - ma)) + "\"/>\n      <geometry><cylinder radius=\"" + num(r) +
           "\" length=\"" + num((mb - ma).norm()) + "\"/></geometry>\n      <material name=\"" +
           material + "\"/>\n    </visual>\n" + sphere(a, r, material) + sphere(b, r, material);
  }
  /// A marker's skin slide (m/rad in its bone's frame; nothing when zero: the file stays as
  /// it was without one).
  std::string skinSlide(const Eigen::Vector3d& v) const {
    if (v.isZero(0.0)) return "";
    return "    <hand_ik_skin_slide xyz=\"" + vec(mirrorPoint(v, side_)) + "\"/>\n";
  }
  std::ostringstream& out() { return out_; }

 private:
  Side side_;
  std::ostringstream out_;
};

const char* const kFingerNames[kFingers] = {"thumb", "index", "middle", "ring", "little"};

/// Link names per finger: the link after the abduction joint, then the three bones, the tip.
std::array<std::string, 5> fingerLinks(int f) {
  const std::string n = kFingerNames[f];
  if (f == 0) return {n + "_base", n + "_metacarpal", n + "_proximal", n + "_distal", n + "_tip"};
  return {n + "_base", n + "_proximal", n + "_intermediate", n + "_distal", n + "_tip"};
}

void requireFinite(double v, const std::string& what) {
  if (!std::isfinite(v)) throw DimensionsError("hand dimensions: " + what + " is not finite");
}
void requirePositive(double v, const std::string& what) {
  requireFinite(v, what);
  if (v <= 0.0) throw DimensionsError("hand dimensions: " + what + " must be > 0, is " + num(v));
}
void requireFiniteVec(const Eigen::Vector3d& v, const std::string& what) {
  for (int i = 0; i < 3; ++i) requireFinite(v[i], what);
}

}  // namespace

HandDimensions anthropometricDimensions(double hand_length, double hand_breadth) {
  for (const auto& [v, what] : {std::pair<double, const char*>{hand_length, "hand length"},
                                std::pair<double, const char*>{hand_breadth, "hand breadth"}}) {
    if (!std::isfinite(v) || v < 0.05 || v > 0.5) {
      throw DimensionsError(std::string("hand dimensions: ") + what +
                            " must be in [0.05, 0.5] m, is " + num(v));
    }
  }
  HandDimensions d;
  d.hand_length = hand_length;
  d.hand_breadth = hand_breadth;
  const double L = hand_length;
  const double B = hand_breadth;
  for (int f = 0; f < kFingers; ++f) {
    const Proportions& p = kProportions[f];
    FingerDimensions& fd = d.finger[f];
    fd.root = {p.root_x * L, p.root_y * B, p.root_z * B};
    fd.rpy = {deg(p.roll), deg(p.pitch), deg(p.yaw)};
    for (int b = 0; b < 3; ++b) {
      fd.bone_length[b] = p.bone[b] * L;
      fd.radius[b] = p.radius * B * kRadiusTaper[b];
    }
    for (int j = 0; j < kFingerJoints; ++j) {
      fd.lower[j] = deg(p.lower[j]);
      fd.upper[j] = deg(p.upper[j]);
    }
    fd.tip_marker = {fd.bone_length[2] - kTipMarkerSetback, 0.0, kTipMarkerDorsal};
    fd.middle_marker = {kMiddleMarkerAlongBone * fd.bone_length[f == 0 ? 1 : 0], 0.0,
                        kMiddleMarkerDorsal};
  }
  // Seed layout: hand root over the wrist, palm markers over the index and little MCPs
  // (slightly proximal, on the back of the hand).
  const Eigen::Vector3d up(0.0, 0.0, kPalmMarkerDorsal);
  d.seed_palm_marker[0] = Eigen::Vector3d(0.05 * L, 0.0, 0.0) + up;
  d.seed_palm_marker[1] = Eigen::Vector3d(0.38 * L, 0.25 * B, 0.0) + up;
  d.seed_palm_marker[2] = Eigen::Vector3d(0.34 * L, -0.40 * B, 0.0) + up;
  // Glove layout, fitted to the real recording (/work/shared/data): the three markers form a
  // rigid right-angled triangle (hand_left-hand_right 32.4 mm across, hand_top 44.7 mm distal
  // of hand_right); the <finger>_middle markers put the MCPs about 75 mm distal of the
  // hand_left/hand_right line, so that line lies over the carpus, 0.065 L from the wrist
  // centre (docs/hand_model.md, "Glove markers").
  d.glove_palm_marker[0] = Eigen::Vector3d(0.300 * L, -0.19 * B, 0.0) + up;  // hand_top
  d.glove_palm_marker[1] = Eigen::Vector3d(0.065 * L, 0.19 * B, 0.0) + up;   // hand_left
  d.glove_palm_marker[2] = Eigen::Vector3d(0.065 * L, -0.19 * B, 0.0) + up;  // hand_right
  return d;
}

void validate(const HandDimensions& d) {
  requirePositive(d.hand_length, "hand_length");
  requirePositive(d.hand_breadth, "hand_breadth");
  requirePositive(d.marker_radius, "marker_radius");
  for (int f = 0; f < kFingers; ++f) {
    const std::string n = kFingerNames[f];
    const FingerDimensions& fd = d.finger[f];
    requireFiniteVec(fd.root, n + " root");
    requireFiniteVec(fd.rpy, n + " rpy");
    requireFiniteVec(fd.tip_marker, n + " tip_marker");
    requireFiniteVec(fd.middle_marker, n + " middle_marker");
    requireFiniteVec(fd.middle_marker_slide, n + " middle_marker_slide");
    for (int b = 0; b < 3; ++b) {
      requirePositive(fd.bone_length[b], n + " bone_length[" + std::to_string(b) + "]");
      requirePositive(fd.radius[b], n + " radius[" + std::to_string(b) + "]");
    }
    for (int j = 0; j < kFingerJoints; ++j) {
      const std::string jn = fingerJointName(fingerAt(f), static_cast<FingerJoint>(j));
      requireFinite(fd.lower[j], jn + " lower limit");
      requireFinite(fd.upper[j], jn + " upper limit");
      if (fd.lower[j] > fd.upper[j]) {
        throw DimensionsError("hand dimensions: " + jn + " lower limit " + num(fd.lower[j]) +
                              " > upper limit " + num(fd.upper[j]));
      }
    }
  }
  for (int k = 0; k < kPalmMarkers; ++k) {
    requireFiniteVec(d.seed_palm_marker[k], "seed palm marker");
    requireFiniteVec(d.glove_palm_marker[k], "glove palm marker");
  }
}

std::string makeHandUrdf(const HandDimensions& d, Side side, const std::string& generator) {
  validate(d);
  Writer w(side);
  const std::string robot = std::string("hand_") + sideName(side);
  auto& o = w.out();
  o << "<?xml version=\"1.0\"?>\n"
    << "<!-- Generated by " << generator << ". Do not edit.\n"
    << "     " << sideName(side) << " hand, length " << num(d.hand_length) << " m, breadth "
    << num(d.hand_breadth) << " m. Frames, names, sources: docs/hand_model.md. -->\n"
    << "<robot name=\"" << robot << "\">\n"
    << "  <material name=\"skin\"><color rgba=\"0.93 0.76 0.64 1\"/></material>\n"
    << "  <material name=\"palm\"><color rgba=\"0.85 0.66 0.55 1\"/></material>\n"
    << "  <material name=\"marker\"><color rgba=\"0.2 0.9 0.2 1\"/></material>\n";

  // hand_root: the palm as capsules from the wrist to each finger root.
  std::string palm;
  const Eigen::Vector3d wrist_radial(0.0, 0.12 * d.hand_breadth, 0.0);
  const Eigen::Vector3d wrist_ulnar(0.0, -0.12 * d.hand_breadth, 0.0);
  for (int f = 0; f < kFingers; ++f) {
    const Eigen::Vector3d& root = d.finger[f].root;
    const Eigen::Vector3d from = root.y() >= 0.0 ? wrist_radial : wrist_ulnar;
    palm += w.capsule(from, root, d.finger[f].radius[0], "palm");
  }
  palm += w.capsule(wrist_radial, wrist_ulnar, d.finger[kFingers - 1].radius[0], "palm");
  w.link("hand_root", palm);

  const Eigen::Vector3d x_axis = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d flex_axis = Eigen::Vector3d::UnitY();
  const Eigen::Vector3d abd_axis = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  for (int f = 0; f < kFingers; ++f) {
    const FingerDimensions& fd = d.finger[f];
    const Finger fi = fingerAt(f);
    const auto links = fingerLinks(f);
    const std::string n = kFingerNames[f];
    w.link(links[0], "");
    w.joint(fingerJointName(fi, FingerJoint::kAbduction), "revolute", "hand_root", links[0],
            fd.root, fd.rpy, &abd_axis, fd.lower[0], fd.upper[0]);
    const std::string* parent = &links[0];
    for (int b = 0; b < 3; ++b) {
      w.link(links[b + 1], w.capsule(zero, fd.bone_length[b] * x_axis, fd.radius[b], "skin"));
      const Eigen::Vector3d xyz = b == 0 ? zero : Eigen::Vector3d(fd.bone_length[b - 1], 0, 0);
      w.joint(fingerJointName(fi, static_cast<FingerJoint>(b + 1)), "revolute", *parent,
              links[b + 1], xyz, zero, &flex_axis, fd.lower[b + 1], fd.upper[b + 1]);
      parent = &links[b + 1];
    }
    w.link(links[4], "");
    w.joint(n + "_tip_fixed", "fixed", links[3], links[4], Eigen::Vector3d(fd.bone_length[2], 0, 0),
            zero);
    // Markers of both layouts on this finger.
    const std::string tip = "marker_" + n + "_tip";
    w.link(tip, w.sphere(zero, d.marker_radius, "marker"));
    w.joint(tip + "_fixed", "fixed", links[3], tip, fd.tip_marker, zero);
    const std::string mid = "marker_" + n + "_middle";
    w.link(mid, w.sphere(zero, d.marker_radius, "marker") + w.skinSlide(fd.middle_marker_slide));
    w.joint(mid + "_fixed", "fixed", f == 0 ? links[2] : links[1], mid, fd.middle_marker, zero);
  }
  for (const MarkerLayout layout : {MarkerLayout::kSeed, MarkerLayout::kGlove}) {
    const auto names = palmMarkerLinks(layout);
    const auto& pos = layout == MarkerLayout::kSeed ? d.seed_palm_marker : d.glove_palm_marker;
    for (int k = 0; k < kPalmMarkers; ++k) {
      w.link(names[k], w.sphere(zero, d.marker_radius, "marker"));
      w.joint(std::string(names[k]) + "_fixed", "fixed", "hand_root", names[k], pos[k], zero);
    }
  }
  o << "</robot>\n";
  return o.str();
}

}  // namespace hand_ik::hand
