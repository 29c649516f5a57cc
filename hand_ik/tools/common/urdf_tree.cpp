#include "common/urdf_tree.hpp"

#include "hand_ik/hand/model.hpp"
#include "hand_ik/io/urdf_pose.hpp"

#include <yaml-cpp/yaml.h>

#include <tinyxml2.h>
#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

namespace hand_ik::tools {

const std::array<const char*, kToolFingers> kFingerNames = {"thumb", "index", "middle", "ring",
                                                            "little"};

namespace {

std::string readFile(const std::string& path, const char* what) {
  std::ifstream in(path);
  if (!in) throw ToolConfigError(std::string("cannot open ") + what + " '" + path + "'");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// link name -> its skin slide (m/rad), from the `<hand_ik_skin_slide xyz="sx sy sz"/>`
/// child of a `<link>`. Throws ToolConfigError naming the link if hand::parseSkinSlide
/// refuses its xyz.
std::map<std::string, Eigen::Vector3d> readSkinSlides(const std::string& xml) {
  std::map<std::string, Eigen::Vector3d> out;
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS) return out;
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) return out;
  for (const tinyxml2::XMLElement* link = robot->FirstChildElement("link"); link != nullptr;
       link = link->NextSiblingElement("link")) {
    const tinyxml2::XMLElement* e = link->FirstChildElement("hand_ik_skin_slide");
    if (e == nullptr) continue;
    const char* name = link->Attribute("name");
    const std::string link_name = name != nullptr ? name : "";
    const char* text = e->Attribute("xyz");
    const std::string xyz = text != nullptr ? text : "";
    Eigen::Vector3d v;
    if (!hand::parseSkinSlide(xyz, v)) throw ToolConfigError(hand::skinSlideError(link_name, xyz));
    if (e->NextSiblingElement("hand_ik_skin_slide") != nullptr) {
      throw ToolConfigError("link '" + link_name + "' has more than one <hand_ik_skin_slide/>");
    }
    out[link_name] = v;
  }
  return out;
}

}  // namespace

UrdfTree UrdfTree::fromString(const std::string& xml, const std::string& root) {
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
  if (!model) throw ToolConfigError("cannot parse the URDF (urdfdom rejected it)");
  const urdf::LinkConstSharedPtr root_link = model->getLink(root);
  if (!root_link) throw ToolConfigError("the URDF has no link '" + root + "'");
  UrdfTree tree;
  std::function<void(const urdf::LinkConstSharedPtr&, int)> add =
      [&](const urdf::LinkConstSharedPtr& link, int parent) {
        Link l;
        l.name = link->name;
        l.parent = parent;
        if (parent >= 0) {
          const urdf::JointConstSharedPtr& j = link->parent_joint;
          l.joint_name = j->name;
          l.origin = io::toIsometry(j->parent_to_joint_origin_transform);
          if (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS) {
            l.axis = Eigen::Vector3d(j->axis.x, j->axis.y, j->axis.z);
            if (l.axis.norm() < 1e-12) throw ToolConfigError("joint '" + j->name + "' has no axis");
            l.axis.normalize();
            l.joint = static_cast<int>(tree.joint_names_.size());
            tree.joint_names_.push_back(j->name);
            const bool limited = j->type == urdf::Joint::REVOLUTE && j->limits;
            tree.lower_.push_back(limited ? j->limits->lower : -M_PI);
            tree.upper_.push_back(limited ? j->limits->upper : M_PI);
            tree.joint_index_[j->name] = l.joint;
          } else if (j->type != urdf::Joint::FIXED) {
            throw ToolConfigError("joint '" + j->name +
                                  "' is neither revolute, continuous nor fixed");
          }
        }
        const int self = static_cast<int>(tree.links_.size());
        tree.link_index_[l.name] = self;
        if (l.joint >= 0) tree.joint_link_.push_back(self);
        tree.links_.push_back(l);
        for (const urdf::LinkSharedPtr& child : link->child_links) add(child, self);
      };
  add(root_link, -1);

  // Skin slides: in the frame of the nearest link at or above the slid one that a movable
  // joint moves, scaled by that joint's angle.
  for (const auto& [name, slide] : readSkinSlides(xml)) {
    const int i = tree.linkIndex(name);
    if (i < 0) {
      throw ToolConfigError("link '" + name +
                            "': <hand_ik_skin_slide/> on a link that is not below '" + root + "'");
    }
    if (!model->getLink(name)->child_links.empty()) {
      throw ToolConfigError("link '" + name +
                            "': <hand_ik_skin_slide/> on a link with child links (a slide moves "
                            "a marker link, a leaf)");
    }
    int bone = i;
    while (bone >= 0 && tree.links_[static_cast<std::size_t>(bone)].joint < 0)
      bone = tree.links_[static_cast<std::size_t>(bone)].parent;
    if (bone < 0) {
      throw ToolConfigError("link '" + name +
                            "': <hand_ik_skin_slide/> on a marker that no revolute joint moves");
    }
    Link& l = tree.links_[static_cast<std::size_t>(i)];
    l.slide = slide;
    l.slide_bone = bone;
    l.slide_joint = tree.links_[static_cast<std::size_t>(bone)].joint;
  }
  return tree;
}

UrdfTree UrdfTree::fromFile(const std::string& path, const std::string& root) {
  try {
    return fromString(readFile(path, "URDF"), root);
  } catch (const ToolConfigError& e) {
    throw ToolConfigError(path + ": " + e.what());
  }
}

int UrdfTree::linkIndex(const std::string& name) const {
  const auto it = link_index_.find(name);
  return it == link_index_.end() ? -1 : it->second;
}

int UrdfTree::requireLink(const std::string& name) const {
  const int i = linkIndex(name);
  if (i < 0) throw ToolConfigError("the URDF has no link '" + name + "' below the root");
  return i;
}

int UrdfTree::jointIndex(const std::string& name) const {
  const auto it = joint_index_.find(name);
  return it == joint_index_.end() ? -1 : it->second;
}

int UrdfTree::requireJoint(const std::string& name) const {
  const int i = jointIndex(name);
  if (i < 0) throw ToolConfigError("the URDF has no movable joint '" + name + "'");
  return i;
}

void UrdfTree::scale(double factor) {
  for (Link& l : links_) {
    l.origin.translation() *= factor;
    l.slide *= factor;
  }
}

void UrdfTree::forwardKinematics(const std::vector<double>& q,
                                 const Eigen::Isometry3d& root_in_world,
                                 std::vector<Eigen::Isometry3d>& poses) const {
  poses.resize(links_.size());
  for (std::size_t i = 0; i < links_.size(); ++i) {
    const Link& l = links_[i];
    if (l.parent < 0) {
      poses[i] = root_in_world;
      continue;
    }
    Eigen::Isometry3d t = poses[static_cast<std::size_t>(l.parent)] * l.origin;
    if (l.joint >= 0) {
      t.rotate(Eigen::AngleAxisd(q[static_cast<std::size_t>(l.joint)], l.axis));
    }
    if (l.slide_joint >= 0) {
      const auto bone = static_cast<std::size_t>(l.slide_bone);
      const Eigen::Isometry3d& bone_pose = bone == i ? t : poses[bone];
      t.translation() +=
          bone_pose.linear() * (l.slide * q[static_cast<std::size_t>(l.slide_joint)]);
    }
    poses[i] = t;
  }
}

std::array<std::string, 4> fingerJointNames(int finger) {
  const std::string f = kFingerNames[static_cast<std::size_t>(finger)];
  if (finger == 0) return {f + "_cmc_abduction", f + "_cmc_flexion", f + "_mcp", f + "_ip"};
  return {f + "_mcp_abduction", f + "_mcp_flexion", f + "_pip", f + "_dip"};
}

HandLayout HandLayout::fromTree(const UrdfTree& tree) {
  HandLayout layout;
  std::string missing;
  for (int f = 0; f < kToolFingers; ++f) {
    FingerLinks& fl = layout.fingers[static_cast<std::size_t>(f)];
    fl.name = kFingerNames[static_cast<std::size_t>(f)];
    const auto names = fingerJointNames(f);
    for (std::size_t j = 0; j < 4; ++j) {
      fl.joint[j] = tree.jointIndex(names[j]);
      if (fl.joint[j] < 0) missing += " joint '" + names[j] + "'";
    }
    for (std::size_t k = 0; k < 3; ++k) {
      fl.centre[k] = fl.joint[k + 1] >= 0 ? tree.jointLink(fl.joint[k + 1]) : -1;
    }
    fl.centre[3] = tree.linkIndex(fl.name + "_tip");
    if (fl.centre[3] < 0) missing += " link '" + fl.name + "_tip'";
  }
  if (!missing.empty()) throw ToolConfigError("the URDF lacks hand parts:" + missing);
  return layout;
}

std::vector<MappedMarker> parseMarkerMapForTools(const std::string& yaml_text,
                                                 const std::string& source, const UrdfTree& tree,
                                                 const HandLayout& layout) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ToolConfigError(source + ": " + e.what());
  }
  const YAML::Node markers = root["markers"];
  if (!markers || !markers.IsMap()) {
    throw ToolConfigError(source + ": needs a map 'markers: {label: marker link, ...}'");
  }
  std::vector<MappedMarker> out;
  std::vector<Eigen::Isometry3d> rest;
  tree.forwardKinematics(std::vector<double>(static_cast<std::size_t>(tree.jointCount()), 0.0),
                         Eigen::Isometry3d::Identity(), rest);
  for (const auto& kv : markers) {
    MappedMarker m;
    m.label = kv.first.as<std::string>();
    m.link = kv.second.as<std::string>();
    m.link_index = tree.linkIndex(m.link);
    if (m.link_index < 0) {
      throw ToolConfigError(source + ": marker '" + m.label + "' maps to link '" + m.link +
                            "', which the URDF does not have");
    }
    int b = m.link_index;
    while (tree.links()[static_cast<std::size_t>(b)].parent >= 0 &&
           tree.links()[static_cast<std::size_t>(b)].joint < 0) {
      b = tree.links()[static_cast<std::size_t>(b)].parent;
    }
    m.bone_link = b;
    m.offset = rest[static_cast<std::size_t>(b)].inverse() *
               rest[static_cast<std::size_t>(m.link_index)].translation();
    const UrdfTree::Link& ml = tree.links()[static_cast<std::size_t>(m.link_index)];
    if (ml.slide_joint >= 0) {  // its slide's bone is the marker's bone (the same search)
      m.slide = ml.slide;
      m.slide_joint = ml.slide_joint;
    }
    for (int f = 0; f < kToolFingers; ++f) {
      const auto& fl = layout.fingers[static_cast<std::size_t>(f)];
      const int abduction_link = tree.jointLink(fl.joint[0]);
      for (int k = 0; k < 3; ++k) {
        if (fl.centre[static_cast<std::size_t>(k)] == b || (k == 0 && abduction_link == b)) {
          m.finger = f;
          m.bone = k;
        }
      }
      if (m.link == "marker_" + fl.name + "_tip") {
        m.is_tip = true;
        m.finger = f;
        if (m.bone < 0) m.bone = 2;
      }
    }
    out.push_back(m);
  }
  return out;
}

std::vector<MappedMarker> loadMarkerMapForTools(const std::string& yaml_path, const UrdfTree& tree,
                                                const HandLayout& layout) {
  return parseMarkerMapForTools(readFile(yaml_path, "marker map"), yaml_path, tree, layout);
}

std::string defaultConfigPath(const std::string& relative) {
  namespace fs = std::filesystem;
  if (const char* share = std::getenv("HAND_IK_SHARE"))
    return (fs::path(share) / relative).string();
  // The installed share directory, then the source tree the tool was built from.
  for (const char* base : {HAND_IK_INSTALL_SHARE_DIR, HAND_IK_SOURCE_DIR}) {
    const fs::path p = fs::path(base) / relative;
    if (fs::exists(p)) return p.string();
  }
  return (fs::path(HAND_IK_SOURCE_DIR) / relative).string();
}

std::string defaultRealRecordingPath() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("HAND_IK_REAL_RECORDING")) return env;
  const std::string beside = defaultConfigPath("../shared/data/qualisys_right_hand_glove.tsv");
  for (const std::string& p :
       {beside, std::string("/work/shared/data/qualisys_right_hand_glove.tsv")})
    if (fs::exists(p)) return p;
  return beside;
}

}  // namespace hand_ik::tools
