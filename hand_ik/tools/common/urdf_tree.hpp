#pragma once
/// The tools' own view of a hand URDF (urdfdom): the link tree below `hand_root`, forward
/// kinematics of every link, and the finger structure of the naming conventions (which
/// links are the joint centres of which finger). Deliberately independent of
/// hand_ik::hand::HandModel, so that the simulator and the evaluator do not share code with
/// the solver they score. Reads our `<hand_ik_skin_slide xyz="sx sy sz"/>` element of a
/// link (docs/hand_model.md, "Skin slide") from the URDF text itself, as urdfdom drops it.
/// Configuration-time only: errors throw ToolConfigError.

#include <array>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace hand_ik::tools {

/// Bad URDF, marker map or option; the message names the link, joint, marker or file.
class ToolConfigError : public std::runtime_error {
 public:
  explicit ToolConfigError(const std::string& message) : std::runtime_error(message) {}
};

inline constexpr int kToolFingers = 5;
/// thumb, index, middle, ring, little.
extern const std::array<const char*, kToolFingers> kFingerNames;

class UrdfTree {
 public:
  struct Link {
    std::string name;
    int parent{-1};          ///< -1 for the root
    std::string joint_name;  ///< joint from the parent ("" for the root)
    int joint{-1};           ///< movable joint index, -1 for fixed
    Eigen::Isometry3d origin{Eigen::Isometry3d::Identity()};
    Eigen::Vector3d axis{Eigen::Vector3d::UnitZ()};
    /// Skin slide (m/rad): the link's origin moves by slide * q[slide_joint] in the frame of
    /// slide_bone, the nearest link at or above it that a movable joint moves; slide_joint is
    /// that link's joint (-1: no slide). Only on a leaf link (a marker link).
    Eigen::Vector3d slide{Eigen::Vector3d::Zero()};
    int slide_joint{-1};
    int slide_bone{-1};
  };

  [[nodiscard]] static UrdfTree fromString(const std::string& xml,
                                           const std::string& root = "hand_root");
  [[nodiscard]] static UrdfTree fromFile(const std::string& path,
                                         const std::string& root = "hand_root");

  [[nodiscard]] const std::vector<Link>& links() const { return links_; }
  [[nodiscard]] int linkIndex(const std::string& name) const;  ///< -1 if absent
  /// Throws ToolConfigError naming the link if absent.
  [[nodiscard]] int requireLink(const std::string& name) const;
  [[nodiscard]] int jointCount() const { return static_cast<int>(joint_names_.size()); }
  [[nodiscard]] const std::vector<std::string>& jointNames() const { return joint_names_; }
  [[nodiscard]] int jointIndex(const std::string& name) const;  ///< -1 if absent
  [[nodiscard]] int requireJoint(const std::string& name) const;
  [[nodiscard]] double lower(int j) const { return lower_[static_cast<std::size_t>(j)]; }
  [[nodiscard]] double upper(int j) const { return upper_[static_cast<std::size_t>(j)]; }
  /// Link of joint j's child.
  [[nodiscard]] int jointLink(int j) const { return joint_link_[static_cast<std::size_t>(j)]; }

  /// Multiplies every joint origin's translation and every skin slide by `factor` (a bigger
  /// or smaller hand, its skin sliding in proportion).
  void scale(double factor);

  /// Pose of every link in the world: root_in_world * origins * joint rotations, a link with
  /// a skin slide moved by R_bone * slide * q. Allocates nothing once `poses` has the size.
  void forwardKinematics(const std::vector<double>& q, const Eigen::Isometry3d& root_in_world,
                         std::vector<Eigen::Isometry3d>& poses) const;

 private:
  std::vector<Link> links_;
  std::vector<std::string> joint_names_;
  std::vector<int> joint_link_;
  std::vector<double> lower_, upper_;
  std::map<std::string, int> link_index_, joint_index_;
};

/// URDF joint names of a finger, FingerJoint order (abduction, flexion, middle, distal).
[[nodiscard]] std::array<std::string, 4> fingerJointNames(int finger);

/// The finger structure of the conventions, found in a UrdfTree.
struct HandLayout {
  struct FingerLinks {
    std::string name;
    std::array<int, 4> joint;  ///< joint indices, FingerJoint order
    /// Joint-centre links: child of the flexion joint (MCP / thumb CMC), of the middle joint
    /// (PIP / MCP), of the distal joint (DIP / IP), and `<f>_tip`.
    std::array<int, 4> centre;
  };
  int root_link{0};  ///< hand_root
  std::array<FingerLinks, kToolFingers> fingers;

  /// Throws ToolConfigError naming every missing joint or link.
  [[nodiscard]] static HandLayout fromTree(const UrdfTree& tree);
};

/// A mocap marker mapped to a link of the URDF (config/markers_*.yaml).
struct MappedMarker {
  std::string label;
  std::string link;
  int link_index{-1};
  /// Nearest ancestor with a movable joint (or the root): the bone the marker is glued to,
  /// and the marker's constant offset in that link's frame.
  int bone_link{-1};
  Eigen::Vector3d offset{Eigen::Vector3d::Zero()};
  /// Its link's skin slide (UrdfTree::Link::slide, in bone_link's frame, m/rad) and the
  /// joint it scales with (-1: none): in bone_link it is at offset + slide * q[slide_joint].
  Eigen::Vector3d slide{Eigen::Vector3d::Zero()};
  int slide_joint{-1};
  int finger{-1};      ///< finger whose centre links contain bone_link, -1 for the palm
  int bone{-1};        ///< 0..2: bone from centre[bone] to centre[bone + 1]; -1 for the palm
  bool is_tip{false};  ///< the marker of `marker_<f>_tip`
};

/// Reads `markers: {label: link, ...}` and resolves every link in the tree. Throws
/// ToolConfigError naming the file and the missing link.
[[nodiscard]] std::vector<MappedMarker> loadMarkerMapForTools(const std::string& yaml_path,
                                                              const UrdfTree& tree,
                                                              const HandLayout& layout);
[[nodiscard]] std::vector<MappedMarker> parseMarkerMapForTools(const std::string& yaml_text,
                                                               const std::string& source,
                                                               const UrdfTree& tree,
                                                               const HandLayout& layout);

/// A file of the package's share directory (e.g. "config/urdf/hand_right.urdf"): under
/// $HAND_IK_SHARE if set, else the install share directory, else the source tree the tool was
/// built from (the first where it exists).
[[nodiscard]] std::string defaultConfigPath(const std::string& relative);

/// The real glove recording (qualisys_right_hand_glove.tsv) the benchmarks default to:
/// $HAND_IK_REAL_RECORDING if set, else ../shared/data/ beside the package's share directory
/// or source tree (defaultConfigPath), else /work/shared/data/; the first that exists, else
/// the source tree's path (so that the error of reading it names where it was looked for).
[[nodiscard]] std::string defaultRealRecordingPath();

}  // namespace hand_ik::tools
