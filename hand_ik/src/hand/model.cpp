#include "hand_ik/hand/model.hpp"

#include "hand_ik/io/urdf_pose.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include <tinyxml2.h>
#include <urdf_parser/urdf_parser.h>
#include <yaml-cpp/yaml.h>

namespace hand_ik::hand {

const char* fingerName(Finger f) noexcept {
  switch (f) {
    case Finger::kThumb:
      return "thumb";
    case Finger::kIndex:
      return "index";
    case Finger::kMiddle:
      return "middle";
    case Finger::kRing:
      return "ring";
    case Finger::kLittle:
      return "little";
  }
  return "?";
}

const char* sideName(Side s) noexcept {
  return s == Side::kRight ? "right" : "left";
}

std::string fingerJointName(Finger f, FingerJoint j) {
  static const char* const kThumbJoints[kFingerJoints] = {"cmc_abduction", "cmc_flexion", "mcp",
                                                          "ip"};
  static const char* const kJoints[kFingerJoints] = {"mcp_abduction", "mcp_flexion", "pip", "dip"};
  const int k = static_cast<int>(j);
  return std::string(fingerName(f)) + "_" + (f == Finger::kThumb ? kThumbJoints[k] : kJoints[k]);
}

std::array<const char*, kPalmMarkers> palmMarkerLinks(MarkerLayout layout) noexcept {
  if (layout == MarkerLayout::kSeed) {
    return {{"marker_hand_root", "marker_palm_radial", "marker_palm_ulnar"}};
  }
  return {{"marker_hand_top", "marker_hand_left", "marker_hand_right"}};
}

// ---------------------------------------------------------------------------------------
// Marker map
// ---------------------------------------------------------------------------------------

MarkerMap parseMarkerMap(const std::string& yaml_text, const std::string& source) {
  MarkerMap map;
  map.source = source;
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ModelError("marker map " + source + ": not valid YAML: " + e.what());
  }
  const YAML::Node markers = root["markers"];
  if (!markers || !markers.IsMap()) {
    throw ModelError("marker map " + source +
                     ": needs a mapping 'markers: {<mocap label>: <marker link>, ...}'");
  }
  std::vector<std::string> problems;
  std::set<std::string> labels, links;
  for (const auto& kv : markers) {
    std::string label, link;
    try {
      label = kv.first.as<std::string>();
      link = kv.second.as<std::string>();
    } catch (const YAML::Exception&) {
      problems.push_back("an entry is not 'label: link' (line " +
                         std::to_string(kv.first.Mark().line + 1) + ")");
      continue;
    }
    if (!labels.insert(label).second) problems.push_back("label '" + label + "' appears twice");
    if (!links.insert(link).second) {
      problems.push_back("marker link '" + link + "' is mapped by two labels");
    }
    map.entries.emplace_back(label, link);
  }
  if (!problems.empty()) {
    std::string msg = "marker map " + source + ":";
    for (const auto& p : problems) msg += "\n  - " + p;
    throw ModelError(msg);
  }
  return map;
}

MarkerMap loadMarkerMap(const std::string& yaml_path) {
  std::ifstream in(yaml_path);
  if (!in) throw ModelError("marker map " + yaml_path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseMarkerMap(ss.str(), yaml_path);
}

// ---------------------------------------------------------------------------------------
// HandModel
// ---------------------------------------------------------------------------------------

namespace {

/// link name -> the xyz text of its <hand_ik_skin_slide/> (urdfdom keeps no unknown
/// elements, so the URDF text is read for them).
std::map<std::string, std::string> skinSlides(const std::string& urdf_xml) {
  std::map<std::string, std::string> out;
  tinyxml2::XMLDocument doc;
  if (doc.Parse(urdf_xml.c_str()) != tinyxml2::XML_SUCCESS) return out;
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) return out;
  for (const auto* l = robot->FirstChildElement("link"); l != nullptr;
       l = l->NextSiblingElement("link")) {
    const auto* e = l->FirstChildElement("hand_ik_skin_slide");
    if (e == nullptr || l->Attribute("name") == nullptr) continue;
    out[l->Attribute("name")] = e->Attribute("xyz") != nullptr ? e->Attribute("xyz") : "";
  }
  return out;
}

const char* jointTypeName(int type) {
  switch (type) {
    case urdf::Joint::REVOLUTE:
      return "revolute";
    case urdf::Joint::CONTINUOUS:
      return "continuous";
    case urdf::Joint::PRISMATIC:
      return "prismatic";
    case urdf::Joint::FLOATING:
      return "floating";
    case urdf::Joint::PLANAR:
      return "planar";
    case urdf::Joint::FIXED:
      return "fixed";
    default:
      return "unknown";
  }
}

/// Expected link names moved by the flexion, middle and distal joints, then the tip link.
std::array<std::string, 4> boneLinkNames(Finger f) {
  const std::string n = fingerName(f);
  if (f == Finger::kThumb) {
    return {n + "_metacarpal", n + "_proximal", n + "_distal", n + "_tip"};
  }
  return {n + "_proximal", n + "_intermediate", n + "_distal", n + "_tip"};
}

bool startsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

}  // namespace

bool parseSkinSlide(const std::string& xyz, Eigen::Vector3d& slide) {
  std::istringstream in(xyz);
  Eigen::Vector3d v;
  in >> v.x() >> v.y() >> v.z();
  std::string rest_of_text;
  if (in.fail() || (in >> rest_of_text) || !v.allFinite() || v.norm() > kMaxSkinSlide) return false;
  slide = v;
  return true;
}

std::string skinSlideError(const std::string& link, const std::string& xyz) {
  return "link '" + link + "': <hand_ik_skin_slide xyz=\"" + xyz +
         "\"/> must be three finite numbers (m/rad), at most " + std::to_string(kMaxSkinSlide) +
         " m/rad long";
}

HandModel HandModel::fromUrdfFile(const std::string& path, const MarkerMap& map,
                                  const std::string& root_link) {
  std::ifstream in(path);
  if (!in) throw ModelError("URDF " + path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return fromUrdfString(ss.str(), map, root_link);
  } catch (const ModelError& e) {
    throw ModelError("URDF " + path + ": " + e.what());
  }
}

HandModel HandModel::fromUrdfString(const std::string& urdf_xml, const MarkerMap& map,
                                    const std::string& root_link) {
  const urdf::ModelInterfaceSharedPtr urdf = urdf::parseURDF(urdf_xml);
  if (!urdf) throw ModelError("not a valid URDF (urdfdom could not parse it)");
  const std::map<std::string, std::string> slides = skinSlides(urdf_xml);
  const urdf::LinkConstSharedPtr root = urdf->getLink(root_link);
  if (!root)
    throw ModelError("URDF robot '" + urdf->getName() + "' has no link '" + root_link + "'");

  HandModel model;
  model.robot_name_ = urdf->getName();
  std::vector<std::string> problems;

  // Links parents-first (depth-first from the root; children in urdfdom's order).
  std::vector<urdf::LinkConstSharedPtr> order;
  std::map<std::string, int> link_index;
  std::function<void(const urdf::LinkConstSharedPtr&, int)> visit =
      [&](const urdf::LinkConstSharedPtr& l, int parent) {
        const int me = static_cast<int>(model.links_.size());
        LinkModel lm;
        lm.name = l->name;
        lm.parent = parent;
        if (parent >= 0) {
          const urdf::JointConstSharedPtr& j = l->parent_joint;
          lm.joint_name = j->name;
          lm.origin = io::toIsometry(j->parent_to_joint_origin_transform);
          const int type = j->type;
          if (type == urdf::Joint::REVOLUTE || type == urdf::Joint::CONTINUOUS) {
            Eigen::Vector3d axis(j->axis.x, j->axis.y, j->axis.z);
            if (!(axis.norm() > 0.0) || !axis.allFinite()) {
              problems.push_back("joint '" + j->name + "' has a zero or invalid axis");
              axis = Eigen::Vector3d::UnitZ();
            }
            lm.axis = axis.normalized();
            lm.joint = -2;  // movable, index assigned below
          } else if (type != urdf::Joint::FIXED) {
            problems.push_back("joint '" + j->name + "' is " + jointTypeName(type) +
                               "; only revolute, continuous and fixed joints are supported");
          }
        }
        model.links_.push_back(lm);
        order.push_back(l);
        link_index[l->name] = me;
        for (const auto& c : l->child_links) visit(c, me);
      };
  visit(root, -1);
  if (model.linkCount() > kMaxLinks) {
    problems.push_back("the tree under '" + root_link + "' has " +
                       std::to_string(model.linkCount()) +
                       " links, more than kMaxLinks = " + std::to_string(kMaxLinks));
  }
  std::map<std::string, int> joint_link;  // joint name -> link index (all joints of the subtree)
  for (int i = 1; i < model.linkCount(); ++i) joint_link[model.links_[i].joint_name] = i;

  // Rest poses (all movable joints at zero) in the root frame.
  std::vector<Eigen::Isometry3d> rest(model.links_.size(), Eigen::Isometry3d::Identity());
  for (std::size_t i = 1; i < model.links_.size(); ++i) {
    rest[i] = rest[model.links_[i].parent] * model.links_[i].origin;
  }

  // Finger joints first, in canonical order.
  auto limitsOf = [&](int li, double& lo, double& hi) {
    const urdf::JointConstSharedPtr& j = order[li]->parent_joint;
    if (j->type == urdf::Joint::CONTINUOUS || !j->limits) {
      lo = -std::numeric_limits<double>::infinity();
      hi = std::numeric_limits<double>::infinity();
    } else {
      lo = j->limits->lower;
      hi = j->limits->upper;
      if (!(lo <= hi)) problems.push_back("joint '" + j->name + "' has lower limit > upper limit");
    }
  };
  for (int f = 0; f < kFingers; ++f) {
    const Finger fi = fingerAt(f);
    FingerModel& fm = model.fingers_[f];
    fm.finger = fi;
    const auto bones = boneLinkNames(fi);
    for (int j = 0; j < kFingerJoints; ++j) {
      const std::string name = fingerJointName(fi, static_cast<FingerJoint>(j));
      const auto it = joint_link.find(name);
      if (it == joint_link.end()) {
        problems.push_back((urdf->getJoint(name)
                                ? "joint '" + name + "' is not below link '" + root_link + "'"
                                : "missing joint '" + name + "'"));
        continue;
      }
      const int li = it->second;
      LinkModel& lm = model.links_[li];
      if (lm.joint != -2) {
        problems.push_back("joint '" + name + "' must be revolute or continuous, is " +
                           jointTypeName(order[li]->parent_joint->type));
        continue;
      }
      lm.joint = static_cast<int>(model.joint_link_.size());
      double lo = 0.0, hi = 0.0;
      limitsOf(li, lo, hi);
      model.joint_link_.push_back(li);
      model.lower_.push_back(lo);
      model.upper_.push_back(hi);
      fm.joint[j] = lm.joint;
      fm.joint_child_link[j] = li;
      fm.joint_position[j] = (rest[lm.parent] * lm.origin).translation();
      fm.axis_local[j] = lm.axis;
      fm.axis_at_rest[j] = rest[li].linear() * lm.axis;
      fm.lower[j] = lo;
      fm.upper[j] = hi;
      if (j >= 1 && lm.name != bones[j - 1]) {
        problems.push_back("joint '" + name + "' moves link '" + lm.name + "', expected '" +
                           bones[j - 1] + "'");
      }
      if (j >= 1 && fm.joint_child_link[j - 1] >= 0 && lm.parent != fm.joint_child_link[j - 1]) {
        problems.push_back("joint '" + name + "' does not follow joint '" +
                           fingerJointName(fi, static_cast<FingerJoint>(j - 1)) + "' in the chain");
      }
    }
    const auto tip = link_index.find(bones[3]);
    if (tip == link_index.end()) {
      problems.push_back("missing link '" + bones[3] + "'");
    } else {
      fm.tip_link = tip->second;
      fm.tip_position = rest[fm.tip_link].translation();
      // The tip must hang from the distal link through fixed joints only.
      int a = fm.tip_link;
      while (a >= 0 && a != fm.joint_child_link[3] && model.links_[a].joint == -1) {
        a = model.links_[a].parent;
      }
      if (fm.joint_child_link[3] >= 0 && a != fm.joint_child_link[3]) {
        problems.push_back("link '" + bones[3] + "' is not fixed to link '" + bones[2] + "'");
      }
    }
    for (const auto& b : bones) {
      if (link_index.count(b) == 0 && b != bones[3] && urdf->getLink(b) == nullptr) {
        problems.push_back("missing link '" + b + "'");
      }
    }
    if (fm.joint[3] >= 0 && fm.joint[2] >= 0 && fm.joint[1] >= 0 && fm.tip_link >= 0) {
      fm.bone_length[0] = (fm.joint_position[2] - fm.joint_position[1]).norm();
      fm.bone_length[1] = (fm.joint_position[3] - fm.joint_position[2]).norm();
      fm.bone_length[2] = (fm.tip_position - fm.joint_position[3]).norm();
    }
    model.palm_.finger_root[f] = fm.joint_position[1];
  }
  // Any other movable joint, in tree order.
  for (int i = 1; i < model.linkCount(); ++i) {
    LinkModel& lm = model.links_[i];
    if (lm.joint != -2) continue;
    lm.joint = static_cast<int>(model.joint_link_.size());
    double lo = 0.0, hi = 0.0;
    limitsOf(i, lo, hi);
    model.joint_link_.push_back(i);
    model.lower_.push_back(lo);
    model.upper_.push_back(hi);
  }
  if (model.jointCount() > kMaxJoints) {
    problems.push_back("the tree has " + std::to_string(model.jointCount()) +
                       " movable joints, more than kMaxJoints = " + std::to_string(kMaxJoints));
  }
  const bool fingers_ok = problems.empty();

  // Markers.
  const std::string src = "marker map " + map.source;
  for (const auto& [label, link] : map.entries) {
    if (!startsWith(link, "marker_")) {
      problems.push_back(src + ": label '" + label + "' maps to link '" + link +
                         "', which is not a marker link (marker_<name>)");
      continue;
    }
    const auto it = link_index.find(link);
    if (it == link_index.end()) {
      problems.push_back(src + ": label '" + label + "' maps to link '" + link + "', which " +
                         (urdf->getLink(link) ? "is not below '" + root_link + "'"
                                              : std::string("the URDF does not have")));
      continue;
    }
    MarkerModel mm;
    mm.label = label;
    mm.link = link;
    mm.link_index = it->second;
    int bone = mm.link_index;
    while (bone > 0 && model.links_[bone].joint < 0) bone = model.links_[bone].parent;
    mm.bone_link = bone;
    mm.offset_in_bone = (rest[bone].inverse() * rest[mm.link_index]).translation();
    if (const auto slide = slides.find(link); slide != slides.end()) {
      Eigen::Vector3d v;
      if (!parseSkinSlide(slide->second, v)) {
        problems.push_back(skinSlideError(link, slide->second));
      } else if (bone <= 0 || model.links_[bone].joint < 0) {
        problems.push_back("link '" + link +
                           "': <hand_ik_skin_slide/> on a marker that no joint moves");
      } else {
        mm.slide_joint = model.links_[bone].joint;
        mm.slide_in_bone = v;
      }
    }
    for (int f = 0; f < kFingers; ++f) {
      const std::string n = fingerName(fingerAt(f));
      if (link == "marker_" + n + "_tip") {
        mm.role = MarkerRole::kTip;
        mm.finger = fingerAt(f);
      } else if (link == "marker_" + n + "_middle") {
        mm.role = MarkerRole::kMiddle;
        mm.finger = fingerAt(f);
      }
    }
    model.markers_.push_back(mm);
  }
  if (model.markerCount() > kMaxMarkers) {
    problems.push_back(src + ": " + std::to_string(model.markerCount()) +
                       " markers, more than kMaxMarkers = " + std::to_string(kMaxMarkers));
  }
  auto mapped = [&](const std::string& link) {
    for (int m = 0; m < model.markerCount(); ++m) {
      if (model.markers_[m].link == link) return m;
    }
    return -1;
  };
  auto mapsLink = [&](const std::string& link) {
    for (const auto& e : map.entries) {
      if (e.second == link) return true;
    }
    return false;
  };
  int count[2] = {0, 0};
  for (int l = 0; l < 2; ++l) {
    for (const char* name : palmMarkerLinks(static_cast<MarkerLayout>(l))) {
      count[l] += mapsLink(name) ? 1 : 0;
    }
  }
  if (count[0] == kPalmMarkers && count[1] == kPalmMarkers) {
    problems.push_back(src + ": maps the palm markers of both layouts (seed and glove); use one");
  } else if (count[0] != kPalmMarkers && count[1] != kPalmMarkers) {
    const MarkerLayout nearest = count[1] > count[0] ? MarkerLayout::kGlove : MarkerLayout::kSeed;
    std::string missing;
    for (const char* name : palmMarkerLinks(nearest)) {
      if (!mapsLink(name)) missing += std::string(missing.empty() ? "" : ", ") + "'" + name + "'";
    }
    problems.push_back(src + ": no label for palm marker link(s) " + missing + " (" +
                       (nearest == MarkerLayout::kSeed ? "seed" : "glove") + " layout)");
  } else {
    model.palm_.layout = count[0] == kPalmMarkers ? MarkerLayout::kSeed : MarkerLayout::kGlove;
    const auto names = palmMarkerLinks(model.palm_.layout);
    for (int k = 0; k < kPalmMarkers; ++k) {
      const int m = mapped(names[k]);
      if (m < 0) continue;  // reported above (link missing from the URDF)
      MarkerModel& mm = model.markers_[m];
      if (mm.bone_link != 0) {
        problems.push_back("palm marker link '" + mm.link + "' is not fixed to '" + root_link +
                           "'");
      }
      mm.role = MarkerRole::kPalm;
      mm.palm_slot = k;
      model.palm_.marker[k] = m;
      model.palm_.marker_position[k] = rest[mm.link_index].translation();
    }
  }
  for (int f = 0; f < kFingers; ++f) {
    const std::string tip = "marker_" + std::string(fingerName(fingerAt(f))) + "_tip";
    if (!mapsLink(tip)) problems.push_back(src + ": no label for marker link '" + tip + "'");
    const std::string mid = "marker_" + std::string(fingerName(fingerAt(f))) + "_middle";
    model.fingers_[f].tip_marker = mapped(tip);
    model.fingers_[f].middle_marker = mapped(mid);
    const int tm = model.fingers_[f].tip_marker;
    if (fingers_ok && tm >= 0 &&
        model.markers_[tm].bone_link != model.fingers_[f].joint_child_link[3]) {
      problems.push_back("marker link '" + tip + "' is not fixed to link '" +
                         boneLinkNames(fingerAt(f))[2] + "'");
    }
  }

  if (!problems.empty()) {
    std::string msg = "hand model from URDF robot '" + urdf->getName() + "' has " +
                      std::to_string(problems.size()) + " problem(s):";
    for (const auto& p : problems) msg += "\n  - " + p;
    throw ModelError(msg);
  }
  model.side_ = model.fingers_[index(Finger::kThumb)].joint_position[1].y() >= 0.0 ? Side::kRight
                                                                                   : Side::kLeft;
  return model;
}

int HandModel::jointIndex(std::string_view name) const noexcept {
  for (int i = 0; i < jointCount(); ++i) {
    if (links_[joint_link_[i]].joint_name == name) return i;
  }
  return -1;
}

int HandModel::linkIndex(std::string_view name) const noexcept {
  for (int i = 0; i < linkCount(); ++i) {
    if (links_[i].name == name) return i;
  }
  return -1;
}

int HandModel::markerIndex(std::string_view label) const noexcept {
  for (int m = 0; m < markerCount(); ++m) {
    if (markers_[m].label == label) return m;
  }
  return -1;
}

// ---------------------------------------------------------------------------------------
// Forward kinematics
// ---------------------------------------------------------------------------------------

HandData::HandData(const HandModel& model) noexcept {
  link_pose.fill(Eigen::Isometry3d::Identity());
  marker_position.fill(Eigen::Vector3d::Zero());
  (void)model;
}

FkStatus forwardKinematics(const HandModel& model, const double* joint_angles,
                           const Eigen::Isometry3d& root_in_world,
                           Eigen::Isometry3d* link_poses_out) noexcept {
  FkStatus status = FkStatus::kOk;
  if (root_in_world.matrix().allFinite()) {
    link_poses_out[0] = root_in_world;
  } else {
    link_poses_out[0] = Eigen::Isometry3d::Identity();
    status = FkStatus::kNonFiniteInput;
  }
  const int n = model.linkCount();
  for (int i = 1; i < n; ++i) {
    const LinkModel& l = model.link(i);
    const Eigen::Isometry3d& parent = link_poses_out[l.parent];
    Eigen::Isometry3d& out = link_poses_out[i];
    out.translation() = parent.translation() + parent.linear() * l.origin.translation();
    if (l.joint < 0) {
      out.linear() = parent.linear() * l.origin.linear();
      continue;
    }
    double q = joint_angles[l.joint];
    if (!std::isfinite(q)) {
      q = 0.0;
      status = FkStatus::kNonFiniteInput;
    }
    // Rodrigues: R = c I + s [a]x + (1 - c) a a^T (axis a is unit).
    const double c = std::cos(q);
    const double sn = std::sin(q);
    const Eigen::Vector3d& a = l.axis;
    Eigen::Matrix3d r = (1.0 - c) * (a * a.transpose());
    r.diagonal().array() += c;
    r(0, 1) -= sn * a.z();
    r(1, 0) += sn * a.z();
    r(0, 2) += sn * a.y();
    r(2, 0) -= sn * a.y();
    r(1, 2) -= sn * a.x();
    r(2, 1) += sn * a.x();
    out.linear() = parent.linear() * (l.origin.linear() * r);
  }
  // Skin slide: a marker link (a leaf) moved in its bone's frame by slide * q.
  for (int m = 0; m < model.markerCount(); ++m) {
    const MarkerModel& mm = model.marker(m);
    if (mm.slide_joint < 0) continue;
    const double q = joint_angles[mm.slide_joint];
    if (!std::isfinite(q)) continue;  // (reported above; the joint was taken as 0)
    link_poses_out[mm.link_index].translation() +=
        link_poses_out[mm.bone_link].linear() * (mm.slide_in_bone * q);
  }
  return status;
}

void markerPositions(const HandModel& model, const Eigen::Isometry3d* link_poses,
                     Eigen::Vector3d* marker_positions_out) noexcept {
  for (int m = 0; m < model.markerCount(); ++m) {
    marker_positions_out[m] = link_poses[model.marker(m).link_index].translation();
  }
}

FkStatus forwardKinematics(const HandModel& model, const double* joint_angles,
                           const Eigen::Isometry3d& root_in_world, HandData& data) noexcept {
  const FkStatus s = forwardKinematics(model, joint_angles, root_in_world, data.link_pose.data());
  markerPositions(model, data.link_pose.data(), data.marker_position.data());
  return s;
}

}  // namespace hand_ik::hand
