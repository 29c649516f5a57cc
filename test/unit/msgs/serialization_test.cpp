// Every hand_ik_msgs message survives ros::serialization with every field intact.
#include <gtest/gtest.h>
#include <hand_ik_msgs/FingerStatus.h>
#include <hand_ik_msgs/HandStatus.h>
#include <hand_ik_msgs/Marker.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <ros/serialization.h>

#include <cstdint>
#include <vector>

namespace {

template <typename M>
M roundTrip(const M& in) {
  namespace ser = ros::serialization;
  const uint32_t size = ser::serializationLength(in);
  std::vector<uint8_t> buffer(size);
  ser::OStream out(buffer.data(), size);
  ser::serialize(out, in);
  EXPECT_EQ(out.getLength(), 0u) << "serialised fewer bytes than serializationLength";
  M result;
  ser::IStream stream(buffer.data(), size);
  ser::deserialize(stream, result);
  return result;
}

hand_ik_msgs::Marker makeMarker(const char* label, double x, bool occluded, float residual) {
  hand_ik_msgs::Marker m;
  m.label = label;
  m.subject_name = "right_hand";
  m.segment_name = "palm";
  m.position.x = x;
  m.position.y = -0.25;
  m.position.z = 1.5e-3;
  m.occluded = occluded;
  m.residual = residual;
  return m;
}

void expectSame(const hand_ik_msgs::Marker& a, const hand_ik_msgs::Marker& b) {
  EXPECT_EQ(a.label, b.label);
  EXPECT_EQ(a.subject_name, b.subject_name);
  EXPECT_EQ(a.segment_name, b.segment_name);
  EXPECT_EQ(a.position.x, b.position.x);
  EXPECT_EQ(a.position.y, b.position.y);
  EXPECT_EQ(a.position.z, b.position.z);
  EXPECT_EQ(a.occluded, b.occluded);
  EXPECT_EQ(a.residual, b.residual);
}

TEST(Serialization, Marker) {
  const auto in = makeMarker("index_tip", 0.123456789012345, true, 0.0004f);
  expectSame(roundTrip(in), in);
}

TEST(Serialization, MarkerArray) {
  hand_ik_msgs::MarkerArray in;
  in.header.seq = 7;
  in.header.stamp = ros::Time(1234, 567890123);
  in.header.frame_id = "mocap";
  in.frame_number = 0x1234567890ULL;  // beyond 32 bits
  in.markers.push_back(makeMarker("thumb_tip", 0.1, false, -1.0f));
  in.markers.push_back(makeMarker("hand_top", -0.2, true, 0.25f));
  in.markers.push_back(makeMarker("", 0.0, false, 0.0f));
  const auto out = roundTrip(in);
  EXPECT_EQ(out.header.seq, in.header.seq);
  EXPECT_EQ(out.header.stamp, in.header.stamp);
  EXPECT_EQ(out.header.frame_id, in.header.frame_id);
  EXPECT_EQ(out.frame_number, in.frame_number);
  ASSERT_EQ(out.markers.size(), in.markers.size());
  for (size_t i = 0; i < in.markers.size(); ++i) expectSame(out.markers[i], in.markers[i]);
}

TEST(Serialization, FingerStatus) {
  hand_ik_msgs::FingerStatus in;
  in.name = "little";
  in.status = hand_ik_msgs::FingerStatus::STALLED;
  in.iterations = 65535;
  in.residual = 1.25e-4f;
  const auto out = roundTrip(in);
  EXPECT_EQ(out.name, in.name);
  EXPECT_EQ(out.status, in.status);
  EXPECT_EQ(out.iterations, in.iterations);
  EXPECT_EQ(out.residual, in.residual);
}

TEST(Serialization, HandStatus) {
  hand_ik_msgs::HandStatus in;
  in.header.stamp = ros::Time(42, 1);
  in.header.frame_id = "mocap";
  in.frame_number = 99;
  in.status = hand_ik_msgs::HandStatus::PREDICTED;
  in.solve_time = 3.5e-6f;
  in.missing_markers = {"thumb_tip", "ring_tip"};
  in.rejected_markers = {"little_tip"};
  const char* names[] = {"thumb", "index", "middle", "ring", "little"};
  for (int i = 0; i < 5; ++i) {
    hand_ik_msgs::FingerStatus f;
    f.name = names[i];
    f.status = static_cast<uint8_t>(i);
    f.iterations = static_cast<uint16_t>(i * 3);
    f.residual = i == 0 ? -1.0f : 1e-4f * static_cast<float>(i);
    in.fingers.push_back(f);
  }
  const auto out = roundTrip(in);
  EXPECT_EQ(out.header.stamp, in.header.stamp);
  EXPECT_EQ(out.header.frame_id, in.header.frame_id);
  EXPECT_EQ(out.frame_number, in.frame_number);
  EXPECT_EQ(out.status, in.status);
  EXPECT_EQ(out.solve_time, in.solve_time);
  EXPECT_EQ(out.missing_markers, in.missing_markers);
  EXPECT_EQ(out.rejected_markers, in.rejected_markers);
  ASSERT_EQ(out.fingers.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(out.fingers[i].name, in.fingers[i].name);
    EXPECT_EQ(out.fingers[i].status, in.fingers[i].status);
    EXPECT_EQ(out.fingers[i].iterations, in.fingers[i].iterations);
    EXPECT_EQ(out.fingers[i].residual, in.fingers[i].residual);
  }
}

TEST(Serialization, StatusConstantsAreDistinct) {
  using H = hand_ik_msgs::HandStatus;
  const std::vector<int> codes = {H::OK, H::PREDICTED, H::HOLD, H::RESET, H::INVALID};
  for (size_t i = 0; i < codes.size(); ++i)
    for (size_t j = i + 1; j < codes.size(); ++j) EXPECT_NE(codes[i], codes[j]);
}

TEST(Serialization, FingerStatusConstantsAreDistinct) {
  using F = hand_ik_msgs::FingerStatus;
  const std::vector<int> codes = {F::CONVERGED,   F::UNREACHABLE, F::MAX_ITERATIONS, F::STALLED,
                                  F::PREDICTED,   F::INVALID,     F::TIME_BUDGET,    F::BLENDING,
                                  F::CONSTRAINED, F::LAGGING};
  for (size_t i = 0; i < codes.size(); ++i)
    for (size_t j = i + 1; j < codes.size(); ++j) EXPECT_NE(codes[i], codes[j]);
}

}  // namespace
