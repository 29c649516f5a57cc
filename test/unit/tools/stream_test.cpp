// hand_ik_stream's transforms (tools/common/stream.hpp): unlabelling keeps every visible
// position and empties every label, shuffling permutes, ghosts and body markers are added
// where asked, a merged stream's markers join the frame, swaps last MIN..MAX frames between
// two labelled markers, and the point-cloud conversions carry the same points.
#include "common/stream.hpp"
#include "common/urdf_tree.hpp"

#include <gtest/gtest.h>

#include <sensor_msgs/point_cloud2_iterator.h>
#include <algorithm>
#include <map>
#include <numeric>
#include <set>
#include <string>
#include <tuple>
#include <vector>

namespace hand_ik::tools {
namespace {

hand_ik_msgs::MarkerArray frame(int k, int markers = 8) {
  hand_ik_msgs::MarkerArray a;
  a.header.stamp = ros::Time(10.0 + 0.01 * k);
  a.header.frame_id = "mocap";
  a.frame_number = static_cast<uint64_t>(k);
  for (int m = 0; m < markers; ++m) {
    hand_ik_msgs::Marker mk;
    mk.label = "m" + std::to_string(m);
    mk.position.x = 0.01 * m + 0.001 * k;
    mk.position.y = 0.02 * m;
    mk.position.z = 1.0;
    mk.occluded = (m == 3 && k % 2 == 0);
    a.markers.push_back(mk);
  }
  return a;
}

using Key = std::tuple<double, double, double>;
std::multiset<Key> positions(const hand_ik_msgs::MarkerArray& a, bool visible_only = true) {
  std::multiset<Key> s;
  for (const auto& m : a.markers)
    if (!visible_only || !m.occluded) s.insert({m.position.x, m.position.y, m.position.z});
  return s;
}

TEST(Stream, UnlabelShuffleKeepsTheVisiblePoints) {
  StreamOptions o;
  o.unlabel = true;
  o.shuffle = true;
  StreamTransform t(o);
  int permuted = 0;
  for (int k = 0; k < 50; ++k) {
    const auto in = frame(k);
    const auto out = t.apply(in, nullptr);
    EXPECT_EQ(positions(out), positions(in));
    for (const auto& m : out.markers) {
      EXPECT_TRUE(m.label.empty());
      EXPECT_FALSE(m.occluded);
    }
    EXPECT_EQ(out.frame_number, in.frame_number);
    EXPECT_EQ(out.header.stamp, in.header.stamp);
    bool same_order = true;
    std::size_t j = 0;
    for (const auto& m : in.markers) {
      if (m.occluded) continue;
      same_order = same_order && m.position.x == out.markers[j++].position.x;
    }
    permuted += same_order ? 0 : 1;
  }
  EXPECT_GT(permuted, 40);
}

TEST(Stream, GhostsBodyAndMerge) {
  StreamOptions o;
  o.ghosts = 5;
  o.body = 3;
  o.ghost_box = 1.0;
  o.merge_offset = {0.0, 0.03, 0.0};
  StreamTransform t(o);
  const auto in = frame(1);
  auto other = frame(1, 4);
  const auto out = t.apply(in, &other);
  ASSERT_EQ(out.markers.size(), in.markers.size() + other.markers.size() + 3u + 5u);
  int ghosts = 0, body = 0, merged = 0;
  for (const auto& m : out.markers) {
    if (m.label.empty()) {
      ++ghosts;
      EXPECT_LE(std::abs(m.position.z - 1.0), 0.5 + 1e-9);
    }
    if (m.label.rfind("body_", 0) == 0) ++body;
    if (m.label.rfind("other/", 0) == 0) {
      ++merged;
      const int k = std::stoi(m.label.substr(7));
      EXPECT_DOUBLE_EQ(m.position.y, other.markers[static_cast<std::size_t>(k)].position.y + 0.03);
    }
  }
  EXPECT_EQ(ghosts, 5);
  EXPECT_EQ(body, 3);
  EXPECT_EQ(merged, 4);
}

TEST(Stream, SwapsLastBetweenMinAndMaxFrames) {
  StreamOptions o;
  o.swap_probability = 0.2;
  o.swap_min_length = 3;
  o.swap_max_length = 7;
  StreamTransform t(o);
  // A marker's label is swapped when its position is not its own label's.
  std::vector<int> lengths;
  int run = 0;
  std::set<std::string> swapped_labels;
  for (int k = 0; k < 2000; ++k) {
    auto in = frame(k);
    for (auto& m : in.markers) m.occluded = false;
    const auto out = t.apply(in, nullptr);
    int wrong = 0;
    for (std::size_t i = 0; i < out.markers.size(); ++i) {
      if (out.markers[i].label != in.markers[i].label) {
        ++wrong;
        swapped_labels.insert(in.markers[i].label);
      }
    }
    EXPECT_TRUE(wrong == 0 || wrong == 2) << "frame " << k;
    if (wrong == 2) {
      ++run;
    } else if (run > 0) {
      lengths.push_back(run);
      run = 0;
    }
  }
  ASSERT_GT(lengths.size(), 50u);
  // Back-to-back swaps merge into one run: each run is a sum of swaps of 3..7 frames.
  for (const int l : lengths) EXPECT_GE(l, 3);
  EXPECT_EQ(swapped_labels.size(), 8u);  // every marker swapped at some point
  EXPECT_EQ(t.swappedSamples(), 2u * static_cast<std::size_t>(
                                         std::accumulate(lengths.begin(), lengths.end(), 0) + run));
  StreamOptions bad;
  bad.swap_min_length = 5;
  bad.swap_max_length = 2;
  EXPECT_THROW(StreamTransform{bad}, ToolConfigError);
}

TEST(Stream, PointCloudsCarryTheVisibleMarkers) {
  const auto in = frame(2);  // marker 3 occluded
  const auto pc = toPointCloud(in);
  const auto pc2 = toPointCloud2(in);
  ASSERT_EQ(pc.points.size(), 7u);
  ASSERT_EQ(static_cast<std::size_t>(pc2.width) * pc2.height, 7u);
  EXPECT_EQ(pc.header.frame_id, "mocap");
  EXPECT_EQ(pc2.header.stamp, in.header.stamp);
  EXPECT_EQ(pc.header.seq, 2u);
  sensor_msgs::PointCloud2ConstIterator<float> x(pc2, "x");
  std::size_t i = 0;
  for (const auto& m : in.markers) {
    if (m.occluded) continue;
    EXPECT_FLOAT_EQ(pc.points[i].x, static_cast<float>(m.position.x));
    EXPECT_FLOAT_EQ(*x, static_cast<float>(m.position.x));
    ++x;
    ++i;
  }
}

}  // namespace
}  // namespace hand_ik::tools
