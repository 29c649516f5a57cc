#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "hand_ik/retarget/retargeter.hpp"

namespace hand_ik::retarget {

namespace {

const char* const kFingerKeys[kFingers] = {"thumb", "index", "middle", "ring", "little"};

int fingerOf(const std::string& name) {
  for (int f = 0; f < kFingers; ++f) {
    if (name == kFingerKeys[f]) return f;
  }
  return -1;
}

/// Reads a mapping, naming the key path in every error.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw RetargetError("mapping " + source_ + ": `" + key + "`: " + what);
  }

  void onlyKeys(const YAML::Node& node, const std::string& key,
                const std::set<std::string>& allowed) const {
    if (!node.IsMap()) fail(key, "must be a map");
    for (const auto& kv : node) {
      const std::string k = kv.first.as<std::string>();
      if (allowed.count(k) == 0) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(key.empty() ? k : key + "/" + k, "unknown key (known: " + list + ")");
      }
    }
  }

  double number(const YAML::Node& node, const std::string& key) const {
    try {
      const double v = node.as<double>();
      if (!std::isfinite(v)) fail(key, "must be a finite number");
      return v;
    } catch (const YAML::Exception&) {
      fail(key, "must be a number");
    }
  }

  double positive(const YAML::Node& node, const std::string& key) const {
    const double v = number(node, key);
    if (!(v > 0.0)) fail(key, "must be > 0");
    return v;
  }

  double nonNegative(const YAML::Node& node, const std::string& key) const {
    const double v = number(node, key);
    if (!(v >= 0.0)) fail(key, "must be >= 0");
    return v;
  }

  std::string text(const YAML::Node& node, const std::string& key) const {
    if (!node.IsScalar()) fail(key, "must be a string");
    return node.as<std::string>();
  }

  Eigen::Vector3d vector(const YAML::Node& node, const std::string& key) const {
    if (!node.IsSequence() || node.size() != 3) fail(key, "must be a list of 3 numbers");
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = number(node[i], key + "[" + std::to_string(i) + "]");
    return v;
  }

  PointMap point(const YAML::Node& node, const std::string& key, int default_keypoint) const {
    onlyKeys(node, key, {"link", "offset", "keypoint", "weight"});
    PointMap p;
    if (!node["link"]) fail(key + "/link", "missing");
    p.link = text(node["link"], key + "/link");
    if (node["offset"]) p.offset = vector(node["offset"], key + "/offset");
    p.keypoint = default_keypoint;
    if (node["keypoint"]) {
      const std::string k = text(node["keypoint"], key + "/keypoint");
      if (k == "mcp") {
        p.keypoint = kKeypointMcp;
      } else if (k == "pip") {
        p.keypoint = kKeypointPip;
      } else if (k == "dip") {
        p.keypoint = kKeypointDip;
      } else if (k == "tip") {
        p.keypoint = kKeypointTip;
      } else {
        fail(key + "/keypoint", "'" + k + "' is none of mcp, pip, dip, tip");
      }
    }
    if (node["weight"]) p.weight = nonNegative(node["weight"], key + "/weight");
    return p;
  }

 private:
  std::string source_;
};

}  // namespace

Mapping parseMapping(const std::string& yaml_text, const std::string& source) {
  Mapping m;
  m.source = source;
  const Reader rd(source);
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw RetargetError("mapping " + source + ": not valid YAML: " + e.what());
  }
  rd.onlyKeys(
      root, "",
      {"robot", "root_link", "palm_frame", "scale", "fingers", "pinch", "solver", "couplings"});
  if (root["robot"]) m.robot_name = rd.text(root["robot"], "robot");
  if (root["root_link"]) m.root_link = rd.text(root["root_link"], "root_link");
  if (root["palm_frame"]) {
    const YAML::Node p = root["palm_frame"];
    rd.onlyKeys(p, "palm_frame", {"origin", "x_axis", "z_axis"});
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    Eigen::Vector3d x = Eigen::Vector3d::UnitX(), z = Eigen::Vector3d::UnitZ();
    if (p["origin"]) origin = rd.vector(p["origin"], "palm_frame/origin");
    if (p["x_axis"]) x = rd.vector(p["x_axis"], "palm_frame/x_axis");
    if (p["z_axis"]) z = rd.vector(p["z_axis"], "palm_frame/z_axis");
    if (!(x.norm() > 1e-9)) rd.fail("palm_frame/x_axis", "must not be zero");
    x.normalize();
    z -= x * x.dot(z);
    if (!(z.norm() > 1e-6)) rd.fail("palm_frame/z_axis", "must not be parallel to x_axis");
    z.normalize();
    m.palm.linear().col(0) = x;
    m.palm.linear().col(1) = z.cross(x);
    m.palm.linear().col(2) = z;
    m.palm.translation() = origin;
  }
  if (root["scale"]) m.scale = rd.positive(root["scale"], "scale");
  if (!root["fingers"]) rd.fail("fingers", "missing (map at least one finger)");
  const YAML::Node fingers = root["fingers"];
  rd.onlyKeys(fingers, "fingers", {"thumb", "index", "middle", "ring", "little"});
  for (const auto& kv : fingers) {
    const std::string name = kv.first.as<std::string>();
    const int f = fingerOf(name);
    const std::string key = "fingers/" + name;
    const YAML::Node node = kv.second;
    rd.onlyKeys(node, key, {"link", "offset", "keypoint", "weight", "middle"});
    FingerMap& fm = m.fingers[static_cast<std::size_t>(f)];
    fm.present = true;
    YAML::Node tip = YAML::Clone(node);
    tip.remove("middle");
    fm.tip = rd.point(tip, key, kKeypointTip);
    if (node["middle"]) {
      fm.has_middle = true;
      fm.middle = rd.point(node["middle"], key + "/middle", kKeypointPip);
    }
  }
  if (root["pinch"]) {
    const YAML::Node p = root["pinch"];
    rd.onlyKeys(p, "pinch",
                {"fingers", "contact_distance", "release_distance", "robot_distance", "weight"});
    if (p["fingers"]) {
      if (!p["fingers"].IsSequence()) rd.fail("pinch/fingers", "must be a list of finger names");
      for (std::size_t i = 0; i < p["fingers"].size(); ++i) {
        const std::string k = "pinch/fingers[" + std::to_string(i) + "]";
        const std::string n = rd.text(p["fingers"][i], k);
        const int f = fingerOf(n);
        if (f <= 0) rd.fail(k, "'" + n + "' is none of index, middle, ring, little");
        if (!m.fingers[static_cast<std::size_t>(f)].present) {
          rd.fail(k, "finger '" + n + "' is not mapped under `fingers`");
        }
        m.pinch.fingers.push_back(f);
      }
    }
    if (p["contact_distance"]) {
      m.pinch.contact_distance = rd.nonNegative(p["contact_distance"], "pinch/contact_distance");
    }
    if (p["release_distance"]) {
      m.pinch.release_distance = rd.positive(p["release_distance"], "pinch/release_distance");
    }
    if (p["robot_distance"]) {
      m.pinch.robot_distance = rd.nonNegative(p["robot_distance"], "pinch/robot_distance");
    }
    if (p["weight"]) m.pinch.weight = rd.nonNegative(p["weight"], "pinch/weight");
    if (!(m.pinch.release_distance > m.pinch.contact_distance)) {
      rd.fail("pinch/release_distance", "must be greater than pinch/contact_distance");
    }
  }
  if (root["solver"]) {
    const YAML::Node s = root["solver"];
    rd.onlyKeys(s, "solver",
                {"continuity", "max_iterations", "cold_start_iterations", "step_tolerance",
                 "damping", "use_fabrik", "fabrik_iterations", "fabrik_distance"});
    if (s["continuity"]) m.solver.continuity = rd.nonNegative(s["continuity"], "solver/continuity");
    if (s["max_iterations"]) {
      const double v = rd.positive(s["max_iterations"], "solver/max_iterations");
      m.solver.max_iterations = static_cast<int>(v);
    }
    if (s["cold_start_iterations"]) {
      m.solver.cold_start_iterations =
          static_cast<int>(rd.positive(s["cold_start_iterations"], "solver/cold_start_iterations"));
    }
    if (s["step_tolerance"]) {
      m.solver.step_tolerance = rd.positive(s["step_tolerance"], "solver/step_tolerance");
    }
    if (s["damping"]) m.solver.damping = rd.positive(s["damping"], "solver/damping");
    if (s["use_fabrik"]) {
      try {
        m.solver.use_fabrik = s["use_fabrik"].as<bool>();
      } catch (const YAML::Exception&) {
        rd.fail("solver/use_fabrik", "must be true or false");
      }
    }
    if (s["fabrik_distance"]) {
      m.solver.fabrik_distance = rd.nonNegative(s["fabrik_distance"], "solver/fabrik_distance");
    }
    if (s["fabrik_iterations"]) {
      m.solver.fabrik_iterations =
          static_cast<int>(rd.positive(s["fabrik_iterations"], "solver/fabrik_iterations"));
    }
  }
  if (root["couplings"]) {
    const YAML::Node c = root["couplings"];
    if (!c.IsSequence()) rd.fail("couplings", "must be a list");
    for (std::size_t i = 0; i < c.size(); ++i) {
      const std::string k = "couplings[" + std::to_string(i) + "]";
      rd.onlyKeys(c[i], k, {"joint", "master", "multiplier", "offset"});
      Coupling cp;
      if (!c[i]["joint"]) rd.fail(k + "/joint", "missing");
      if (!c[i]["master"]) rd.fail(k + "/master", "missing");
      cp.joint = rd.text(c[i]["joint"], k + "/joint");
      cp.master = rd.text(c[i]["master"], k + "/master");
      if (c[i]["multiplier"]) cp.multiplier = rd.number(c[i]["multiplier"], k + "/multiplier");
      if (c[i]["offset"]) cp.offset = rd.number(c[i]["offset"], k + "/offset");
      m.couplings.push_back(cp);
    }
  }
  return m;
}

Mapping loadMapping(const std::string& yaml_path) {
  std::ifstream in(yaml_path);
  if (!in) throw RetargetError("mapping " + yaml_path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseMapping(ss.str(), yaml_path);
}

}  // namespace hand_ik::retarget
