#pragma once
/// hand_ik_stream's transforms of a marker stream, as real mocap drivers deliver it:
/// labels stripped and the order shuffled (OptiTrack's, libmotioncapture's and
/// vicon_bridge's unlabelled markers), ghost points, body markers, a second hand merged
/// into the same frames, and label swaps of any length between any two markers. Seeded
/// (std::mt19937_64 through sim.hpp's portable transforms): a seed gives the same output.
///
///   hand_ik::tools::StreamOptions opt;
///   opt.unlabel = true;
///   opt.ghosts = 5;
///   hand_ik::tools::StreamTransform t(opt);
///   const hand_ik_msgs::MarkerArray out = t.apply(in, nullptr);

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <utility>

#include <hand_ik_msgs/MarkerArray.h>
#include <sensor_msgs/PointCloud.h>
#include <sensor_msgs/PointCloud2.h>

namespace hand_ik::tools {

/// What the output topic carries.
enum class StreamOutput { kMarkerArray, kPointCloud, kPointCloud2 };

struct StreamOptions {
  bool unlabel{false};    ///< every label emptied (and occluded markers dropped)
  bool shuffle{false};    ///< marker order permuted per frame
  int ghosts{0};          ///< points per frame uniform in a cube around the markers' centroid
  double ghost_box{1.0};  ///< m: that cube's edge
  int body{0};            ///< body markers: along a forearm behind the markers' centroid
  /// Per frame: chance that a swap of two visible labelled markers starts (none running);
  /// its length is uniform in [swap_min_length, swap_max_length] frames.
  double swap_probability{0.0};
  int swap_min_length{1};
  int swap_max_length{100};
  /// Labels of the merged (second) stream's markers get this prefix (when labels are kept),
  /// and their positions this offset (m): where the second hand passes the first.
  std::string merge_label_prefix{"other/"};
  std::array<double, 3> merge_offset{{0.0, 0.0, 0.0}};
  std::uint64_t seed{1};
};

/// Throws ToolConfigError naming the option.
void validate(const StreamOptions& options);

class StreamTransform {
 public:
  explicit StreamTransform(const StreamOptions& options);
  /// One frame: `other` (may be null) is merged in first, then swaps, body markers, ghosts,
  /// labels and order. Header and frame number are `in`'s.
  [[nodiscard]] hand_ik_msgs::MarkerArray apply(const hand_ik_msgs::MarkerArray& in,
                                                const hand_ik_msgs::MarkerArray* other);
  /// Samples whose label is swapped so far, and swaps started.
  [[nodiscard]] std::size_t swappedSamples() const { return swapped_samples_; }
  [[nodiscard]] std::size_t swaps() const { return swaps_; }

 private:
  StreamOptions options_;
  std::mt19937_64 rng_;
  int swap_left_{0};
  std::string swap_a_, swap_b_;
  std::size_t swapped_samples_{0};
  std::size_t swaps_{0};
};

/// The visible markers as a sensor_msgs/PointCloud (float32) or PointCloud2 (float32 x, y,
/// z), in the array's header (seq = frame number). Labels are lost.
[[nodiscard]] sensor_msgs::PointCloud toPointCloud(const hand_ik_msgs::MarkerArray& in);
[[nodiscard]] sensor_msgs::PointCloud2 toPointCloud2(const hand_ik_msgs::MarkerArray& in);

struct StreamSummary {
  std::size_t frames{0};
  std::size_t swaps{0};
  std::size_t swapped_samples{0};
};

/// Reads `topic` of the bag at `input` (MarkerArray), merges the same topic of `merge`
/// frame by frame when it is not empty (its other topics copied under `merge_ns`), writes
/// the transformed frames as `output_type` on `topic` and copies every other topic.
StreamSummary transformBag(const StreamOptions& options, const std::string& input,
                           const std::string& output, const std::string& topic,
                           StreamOutput output_type, const std::string& merge = "",
                           const std::string& merge_ns = "/other");

}  // namespace hand_ik::tools
