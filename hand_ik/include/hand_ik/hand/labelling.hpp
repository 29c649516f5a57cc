#pragma once
/// Marker labelling: which of a frame's unlabelled points is which marker of the hand.
/// docs/labelling.md has the maths (assignment cost, gates, acquisition).
///
/// Per frame (`Labeller::label`):
///   1. markers assigned in the last frame are predicted at constant velocity and gated
///      by `gate_distance`; the points are assigned to them by an optimal assignment
///      (the Hungarian method, fixed capacity) of cost |x - x̂|² / r²;
///   2. the palm pose of this frame is the rigid fit of the assigned palm markers;
///   3. the other markers (occluded or lost last frame) are predicted from the tracker's
///      last pose (forward kinematics at this frame's palm pose), gated by how far a marker
///      can move relative to the palm since it was last seen and by the finger's reachable
///      set, and assigned from the points left;
///   4. points assigned to no marker (body markers, other subjects, ghosts) are left out.
/// With no track (first frame, after a reset, palm lost) the hand is acquired from any
/// pose: the palm-marker triangle is found among the points by its calibrated side lengths,
/// the fitted palm pose places the fingers' reachable sets, and an assignment of the
/// remaining points to the finger markers scores each triangle; the mirror hand's fingers
/// fall outside them, so each hand finds its own (chirality).
///
/// Two error regimes: the constructor throws std::invalid_argument naming the parameter;
/// `label` and `observe` never throw, never allocate and never write NaN.
///
/// Usage:
///   hand_ik::hand::Labeller labeller(model, hand_ik::hand::LabellerParams{});
///   hand_ik::hand::PointFrame points;          // filled per mocap frame
///   hand_ik::hand::MarkerFrame frame;
///   const auto& report = labeller.label(points, frame);
///   const auto& pose = tracker.update(frame);
///   labeller.observe(pose);                    // the next frame's predictions

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::hand {

/// Points per frame the labeller reads (more are left out, counted in `LabelReport`).
inline constexpr int kMaxPoints = 128;
/// Points near enough to some prediction to enter one assignment (the first kept).
inline constexpr int kMaxCandidates = 64;
/// Points of other markers (left out: body markers, other subjects) tracked at once.
inline constexpr int kMaxOtherTracks = 64;

/// Optimal assignment of rows to columns (rows <= columns) minimising the summed cost:
/// the Hungarian method with potentials (shortest augmenting paths), O(rows² · columns).
/// Fixed capacity, no allocation.
class Assignment {
 public:
  static constexpr int kMaxRows = kMaxMarkers + kMaxOtherTracks;
  static constexpr int kMaxCols = kMaxCandidates + kMaxMarkers;
  /// cost(r, c), row-major with stride kMaxCols. Every row needs a finite column.
  [[nodiscard]] double& cost(int r, int c) noexcept { return cost_[r * kMaxCols + c]; }
  /// Solves for `rows` x `cols`; col_of_row[r] receives row r's column. Returns the total
  /// cost; false-y (negative) when the sizes are out of range.
  double solve(int rows, int cols, int* col_of_row) noexcept;

 private:
  std::array<double, kMaxRows * kMaxCols> cost_{};
  std::array<double, kMaxRows + 1> u_{};
  std::array<double, kMaxCols + 1> v_{}, minv_{};
  std::array<int, kMaxCols + 1> p_{}, way_{};
  std::array<bool, kMaxCols + 1> used_{};
};

/// Labeller parameters. Metres, seconds.
struct LabellerParams {
  /// Largest error of the constant-velocity prediction of a marker seen in the last frame
  /// (m): its gate radius. Hand markers are 15-30 mm apart; the optimal assignment, not the
  /// gate, separates neighbours.
  double gate_distance{0.01};
  /// How fast a finger marker can move relative to the palm (m/s): a marker unseen for t
  /// seconds is searched within gate_distance + max_relative_speed * t of where the
  /// tracker's pose puts it (and within its finger's reachable set).
  double max_relative_speed{2.0};
  /// A finger marker's point is at most this far (m) from the marker's reachable set
  /// (sampled over the URDF joint ranges); also the scale of the acquisition cost.
  double reach_tolerance{0.015};
  /// The palm triangle's side lengths match the model's within this (m), at acquisition and
  /// while tracking (a palm whose assigned sides do not is lost and acquired again).
  double palm_tolerance{0.004};
  /// At acquisition, at least this fraction of the finger markers must be found, and the
  /// best triangle's score (LabelReport::acquisition_cost) be at most max_acquisition_cost
  /// per finger marker. A hand whose markers lie on their reachable sets scores about 0.5;
  /// each one not found adds 3.
  double min_acquired_fraction{0.7};
  double max_acquisition_cost{1.0};
  /// Velocity estimates are clamped to this speed (m/s).
  double max_marker_speed{10.0};
};

/// One frame of points (metres, the mocap frame). `given` is the model marker index the
/// input labelled a point with (-1: unlabelled); it is not used to assign, only to report
/// repairs. Non-finite points are skipped.
struct PointFrame {
  double stamp{0.0};
  int count{0};
  std::array<Eigen::Vector3d, kMaxPoints> position{};
  std::array<std::int8_t, kMaxPoints> given{};
};

enum class LabelStatus : std::uint8_t {
  kTracking = 0,  ///< labelled from the last frame's track
  kAcquired = 1,  ///< no track: the hand was acquired this frame
  kLost = 2,      ///< no track and no hand found: nothing labelled
};

/// What the labeller did with one frame.
struct LabelReport {
  LabelStatus status{LabelStatus::kLost};
  int points{0};    ///< finite points read
  int assigned{0};  ///< markers given a point
  int left_out{0};  ///< points given to no marker (incl. those past kMaxPoints/kMaxCandidates)
  /// Bit m: marker m got a point this frame and had none in the last (after an occlusion,
  /// or at acquisition).
  std::uint32_t reacquired{0};
  /// Bit m: marker m's point carried another label, or none, in labelled input.
  std::uint32_t repaired{0};
  /// The last acquisition attempt: finger markers found, and the score of the best palm
  /// triangle (sum of the normalised side errors and of the finger markers' reach costs,
  /// 3 for each one not found).
  int acquisition_found{0};
  double acquisition_cost{0.0};
  /// Point index of each marker (-1: none); marker of each point (-1: left out).
  std::array<int, kMaxMarkers> point{};
  std::array<int, kMaxPoints> marker{};
};

class Labeller {
 public:
  /// Throws std::invalid_argument naming the parameter when `params` is unusable.
  /// Holds the model by reference.
  Labeller(const HandModel& model, const LabellerParams& params);

  /// Forget the track: the next frame acquires the hand again.
  void reset() noexcept;

  /// Labels one frame: writes `out` (positions and visibility by marker index, stamp).
  [[nodiscard]] const LabelReport& label(const PointFrame& points, MarkerFrame& out) noexcept;

  /// The tracker's pose for the frame just labelled: where the markers not seen will be
  /// looked for (its forward kinematics). Poses with status HOLD or INVALID are ignored.
  void observe(const HandPose& pose) noexcept;

  [[nodiscard]] const LabelReport& report() const noexcept { return report_; }
  [[nodiscard]] const LabellerParams& params() const noexcept { return params_; }
  [[nodiscard]] bool tracking() const noexcept { return tracking_; }

  /// The acquisition cost of marker m at `local` (hand_root frame): min over the reachable
  /// set's samples s within reach_tolerance of |local - s|² / reach_tolerance² +
  /// (abduction_s / half range)² / 4; 1e9 when no sample is that near.
  /// Palm markers: distance to their model position, same scale. Exposed for tests.
  [[nodiscard]] double reachCost(int m, const Eigen::Vector3d& local) const noexcept;

 private:
  struct Sample {
    Eigen::Vector3d position;
    double prior;  ///< (abduction / half range)²
  };
  void acquire(const PointFrame& points) noexcept;
  /// Assignment of rows `markers[0..n)` to the free points; cost from `predicted` and
  /// `radius` per row, gated also by the reach set when `root` is given. Writes report_.
  /// Rows >= kMaxMarkers are other tracks (row - kMaxMarkers).
  void assignStage(const int* markers, int n, const Eigen::Vector3d* predicted,
                   const double* radius, const Eigen::Isometry3d* root,
                   const PointFrame& points) noexcept;
  /// Other tracks not contested by a hand marker: each continued by the nearest free point
  /// within gate_distance.
  void continueOtherTracks(const PointFrame& points) noexcept;
  [[nodiscard]] bool palmConsistent(const PointFrame& points) const noexcept;
  /// local_ from the last observed pose, if not done yet.
  void updateLocal() noexcept;
  [[nodiscard]] bool palmPose(const PointFrame& points, Eigen::Isometry3d& root) const noexcept;

  const HandModel& model_;
  LabellerParams params_;
  LabelReport report_;
  Assignment assignment_;

  /// Per marker: which finger moves it (-1: rigid on the palm), its reachable samples
  /// (indices into samples_), model position at rest (palm markers).
  std::array<int, kMaxMarkers> finger_of_{};
  std::array<int, kMaxMarkers> sample_begin_{}, sample_end_{};
  std::vector<Sample> samples_;
  std::array<double, kFingers> reach_{};  ///< largest root -> marker distance per finger
  std::array<Eigen::Vector3d, kMaxMarkers> rest_local_{};
  std::array<double, 3> palm_side_{};  ///< |p0 p1|, |p0 p2|, |p1 p2|

  // Track.
  bool tracking_{false};
  double last_stamp_{0.0};
  bool have_pose_{false};
  Eigen::Isometry3d root_{Eigen::Isometry3d::Identity()};  ///< this/last frame's palm pose
  std::array<Eigen::Vector3d, kMaxMarkers> local_{};       ///< FK in hand_root (last pose)
  std::array<double, kMaxJoints> angles_{};                ///< the last observed pose's
  bool fk_pending_{false};                                 ///< local_ not yet from angles_
  std::array<Eigen::Vector3d, kMaxMarkers> last_{};        ///< last assigned position
  std::array<Eigen::Vector3d, kMaxMarkers> velocity_{};
  std::array<double, kMaxMarkers> last_seen_{};
  std::array<bool, kMaxMarkers> seen_last_{};  ///< assigned in the last frame
  std::array<bool, kMaxMarkers> ever_seen_{};
  HandData data_;

  /// Points of other markers in the last frame, and since when each was seen (s): a point
  /// seen while marker m was also seen is not m.
  int other_count_{0};
  std::array<Eigen::Vector3d, kMaxOtherTracks> other_{};
  std::array<double, kMaxOtherTracks> other_since_{};
  std::array<bool, kMaxOtherTracks> other_done_{};

  // Scratch.
  std::array<int, kMaxCandidates> candidate_{};
  std::array<int, Assignment::kMaxRows> col_of_row_{};
  std::array<double, kMaxPoints> since_{};  ///< per point: first seen (stamp)
  std::array<bool, kMaxPoints> taken_{};
};

}  // namespace hand_ik::hand
