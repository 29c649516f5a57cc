#include "common/stream.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <Eigen/Core>

#include "common/bag_util.hpp"
#include "common/sim.hpp"
#include "common/urdf_tree.hpp"

namespace hand_ik::tools {
namespace {

bool visible(const hand_ik_msgs::Marker& m) {
  return !m.occluded && std::isfinite(m.position.x) && std::isfinite(m.position.y) &&
         std::isfinite(m.position.z);
}

hand_ik_msgs::Marker point(const Eigen::Vector3d& p) {
  hand_ik_msgs::Marker m;
  m.position.x = p.x();
  m.position.y = p.y();
  m.position.z = p.z();
  m.residual = -1.0f;
  return m;
}

}  // namespace

void validate(const StreamOptions& o) {
  auto bad = [](const std::string& what) { throw ToolConfigError("hand_ik_stream: " + what); };
  if (o.ghosts < 0) bad("--ghosts must be >= 0");
  if (!(o.ghost_box > 0.0 && std::isfinite(o.ghost_box))) bad("--ghost-box must be > 0 (m)");
  if (o.body < 0) bad("--body must be >= 0");
  if (!(o.swap_probability >= 0.0 && o.swap_probability <= 1.0))
    bad("--swap-probability must be in [0, 1]");
  if (o.swap_min_length < 1 || o.swap_max_length < o.swap_min_length)
    bad("--swap-length must be MIN-MAX frames with 1 <= MIN <= MAX");
}

StreamTransform::StreamTransform(const StreamOptions& options)
    : options_(options), rng_(options.seed) {
  validate(options_);
}

hand_ik_msgs::MarkerArray StreamTransform::apply(const hand_ik_msgs::MarkerArray& in,
                                                 const hand_ik_msgs::MarkerArray* other) {
  hand_ik_msgs::MarkerArray out;
  out.header = in.header;
  out.frame_number = in.frame_number;
  out.markers = in.markers;
  if (other != nullptr) {
    for (auto m : other->markers) {
      if (!m.label.empty()) m.label = options_.merge_label_prefix + m.label;
      m.position.x += options_.merge_offset[0];
      m.position.y += options_.merge_offset[1];
      m.position.z += options_.merge_offset[2];
      out.markers.push_back(m);
    }
  }
  // Label swaps: one at a time, between two labelled markers of this frame, for its length
  // (a swap whose markers are not both in a frame skips that frame).
  const double start = uniform01(rng_);
  const double pick_a = uniform01(rng_);
  const double pick_b = uniform01(rng_);
  const double pick_len = uniform01(rng_);
  std::vector<std::size_t> labelled;
  for (std::size_t i = 0; i < out.markers.size(); ++i)
    if (!out.markers[i].label.empty() && visible(out.markers[i])) labelled.push_back(i);
  if (swap_left_ == 0 && labelled.size() >= 2 && options_.swap_probability > 0.0 &&
      start < options_.swap_probability) {
    const std::size_t a = static_cast<std::size_t>(pick_a * static_cast<double>(labelled.size()));
    const std::size_t b =
        (a + 1 + static_cast<std::size_t>(pick_b * static_cast<double>(labelled.size() - 1))) %
        labelled.size();
    swap_a_ = out.markers[labelled[a]].label;
    swap_b_ = out.markers[labelled[b]].label;
    const int span = options_.swap_max_length - options_.swap_min_length + 1;
    swap_left_ = options_.swap_min_length +
                 std::min(span - 1, static_cast<int>(pick_len * static_cast<double>(span)));
    ++swaps_;
  }
  if (swap_left_ > 0) {
    hand_ik_msgs::Marker* a = nullptr;
    hand_ik_msgs::Marker* b = nullptr;
    for (auto& m : out.markers) {
      if (m.label == swap_a_) a = &m;
      if (m.label == swap_b_) b = &m;
    }
    if (a != nullptr && b != nullptr) {
      std::swap(a->label, b->label);
      swapped_samples_ += 2;
    }
    --swap_left_;
  }
  // Body markers and ghosts, around the centroid of the visible markers.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& m : in.markers) {
    if (!visible(m)) continue;
    centroid += Eigen::Vector3d(m.position.x, m.position.y, m.position.z);
    ++n;
  }
  if (n > 0) {
    centroid /= n;
    for (int i = 0; i < options_.body; ++i) {
      // A forearm: 15 cm behind the hand and on, 8 cm apart, slightly off its axis.
      auto m = point(centroid + Eigen::Vector3d(-0.15 - 0.08 * i, 0.02 * (i % 2), -0.03));
      m.label = "body_" + std::to_string(i);
      out.markers.push_back(m);
    }
    for (int i = 0; i < options_.ghosts; ++i) {
      const double x = uniform01(rng_) - 0.5, y = uniform01(rng_) - 0.5, z = uniform01(rng_) - 0.5;
      out.markers.push_back(point(centroid + options_.ghost_box * Eigen::Vector3d(x, y, z)));
    }
  }
  if (options_.unlabel) {
    std::vector<hand_ik_msgs::Marker> kept;
    for (auto& m : out.markers) {
      if (!visible(m)) continue;
      m.label.clear();
      m.subject_name.clear();
      m.segment_name.clear();
      kept.push_back(m);
    }
    out.markers = std::move(kept);
  }
  if (options_.shuffle) {
    for (std::size_t i = out.markers.size(); i > 1; --i) {
      const auto r =
          std::min(i - 1, static_cast<std::size_t>(uniform01(rng_) * static_cast<double>(i)));
      std::swap(out.markers[i - 1], out.markers[r]);
    }
  }
  return out;
}

sensor_msgs::PointCloud toPointCloud(const hand_ik_msgs::MarkerArray& in) {
  sensor_msgs::PointCloud out;
  out.header = in.header;
  out.header.seq = static_cast<uint32_t>(in.frame_number);
  for (const auto& m : in.markers) {
    if (!visible(m)) continue;
    geometry_msgs::Point32 p;
    p.x = static_cast<float>(m.position.x);
    p.y = static_cast<float>(m.position.y);
    p.z = static_cast<float>(m.position.z);
    out.points.push_back(p);
  }
  return out;
}

sensor_msgs::PointCloud2 toPointCloud2(const hand_ik_msgs::MarkerArray& in) {
  sensor_msgs::PointCloud2 out;
  out.header = in.header;
  out.header.seq = static_cast<uint32_t>(in.frame_number);
  std::size_t n = 0;
  for (const auto& m : in.markers) n += visible(m) ? 1 : 0;
  sensor_msgs::PointCloud2Modifier mod(out);
  mod.setPointCloud2FieldsByString(1, "xyz");
  mod.resize(n);
  sensor_msgs::PointCloud2Iterator<float> x(out, "x"), y(out, "y"), z(out, "z");
  for (const auto& m : in.markers) {
    if (!visible(m)) continue;
    *x = static_cast<float>(m.position.x);
    *y = static_cast<float>(m.position.y);
    *z = static_cast<float>(m.position.z);
    ++x;
    ++y;
    ++z;
  }
  return out;
}

StreamSummary transformBag(const StreamOptions& options, const std::string& input,
                           const std::string& output, const std::string& topic,
                           StreamOutput output_type, const std::string& merge,
                           const std::string& merge_ns) {
  StreamTransform transform(options);
  rosbag::Bag in(input, rosbag::bagmode::Read);
  std::vector<hand_ik_msgs::MarkerArray> others;
  rosbag::Bag other_bag;
  if (!merge.empty()) {
    other_bag.open(merge, rosbag::bagmode::Read);
    for (const rosbag::MessageInstance& m : rosbag::View(other_bag, rosbag::TopicQuery(topic))) {
      const auto msg = m.instantiate<hand_ik_msgs::MarkerArray>();
      if (msg) others.push_back(*msg);
    }
    if (others.empty())
      throw ToolConfigError("hand_ik_stream: --merge bag '" + merge + "' has no " + topic);
  }
  AtomicBag out(output);
  StreamSummary summary;
  for (const rosbag::MessageInstance& m : rosbag::View(in)) {
    if (m.getTopic() != topic) {
      out.bag().write(m.getTopic(), m.getTime(), m);
      continue;
    }
    const auto msg = m.instantiate<hand_ik_msgs::MarkerArray>();
    if (!msg)
      throw ToolConfigError("hand_ik_stream: " + topic + " is not hand_ik_msgs/MarkerArray");
    const hand_ik_msgs::MarkerArray* other =
        others.empty() ? nullptr : &others[summary.frames % others.size()];
    const hand_ik_msgs::MarkerArray frame = transform.apply(*msg, other);
    switch (output_type) {
      case StreamOutput::kMarkerArray:
        out.write(topic, m.getTime(), frame);
        break;
      case StreamOutput::kPointCloud:
        out.write(topic, m.getTime(), toPointCloud(frame));
        break;
      case StreamOutput::kPointCloud2:
        out.write(topic, m.getTime(), toPointCloud2(frame));
        break;
    }
    ++summary.frames;
  }
  if (!merge.empty()) {
    for (const rosbag::MessageInstance& m : rosbag::View(other_bag)) {
      if (m.getTopic() == topic) continue;
      out.bag().write(merge_ns + m.getTopic(), m.getTime(), m);
    }
  }
  summary.swaps = transform.swaps();
  summary.swapped_samples = transform.swappedSamples();
  out.commit();
  return summary;
}

}  // namespace hand_ik::tools
