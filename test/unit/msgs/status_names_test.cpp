// The status mappings (conversions.hpp) against the message definitions themselves: every
// constant of HandStatus.msg and FingerStatus.msg has its own name, and every core status
// maps to the constant of the same meaning. A constant added to a .msg file without its
// name here fails the test.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>

#include "conversions.hpp"

namespace {

using hand_ik::node::fingerStatusCode;
using hand_ik::node::fingerStatusName;
using hand_ik::node::handStatusCode;
using hand_ik::node::handStatusName;
namespace hand = hand_ik::hand;
namespace fabrik = hand_ik::fabrik;

/// `uint8 NAME=VALUE` constants of a .msg file (the test runs in the repository root); with
/// `prefix`, only those whose name starts with it, else only those whose name does not
/// start with `exclude` (HandStatus' LABELS_* constants are another field's).
std::map<int, std::string> constants(const std::string& msg_file, const std::string& prefix = "",
                                     const std::string& exclude = "LABELS_") {
  std::ifstream in("hand_ik_msgs/msg/" + msg_file);
  EXPECT_TRUE(in.good()) << "cannot read hand_ik_msgs/msg/" << msg_file;
  std::map<int, std::string> out;
  const std::regex line(R"(^\s*uint8\s+([A-Z_0-9]+)\s*=\s*([0-9]+))");
  std::string text;
  while (std::getline(in, text)) {
    std::smatch m;
    if (!std::regex_search(text, m, line)) continue;
    const std::string name = m[1];
    const bool wanted = prefix.empty() ? name.rfind(exclude, 0) != 0 : name.rfind(prefix, 0) == 0;
    if (wanted) out[std::stoi(m[2])] = name;
  }
  return out;
}

TEST(StatusNames, EveryFingerStatusConstantHasItsName) {
  const auto defined = constants("FingerStatus.msg");
  ASSERT_GE(defined.size(), 8u);
  for (int code = 0; code < 256; ++code) {
    const auto it = defined.find(code);
    const std::string expected = it == defined.end() ? "UNKNOWN" : it->second;
    EXPECT_EQ(fingerStatusName(static_cast<std::uint8_t>(code)), expected) << "code " << code;
  }
}

TEST(StatusNames, EveryHandStatusConstantHasItsName) {
  const auto defined = constants("HandStatus.msg");
  ASSERT_GE(defined.size(), 5u);
  for (int code = 0; code < 256; ++code) {
    const auto it = defined.find(code);
    const std::string expected = it == defined.end() ? "UNKNOWN" : it->second;
    EXPECT_EQ(handStatusName(static_cast<std::uint8_t>(code)), expected) << "code " << code;
  }
}

TEST(StatusNames, EveryLabellingConstantHasItsName) {
  const auto defined = constants("HandStatus.msg", "LABELS_");
  ASSERT_EQ(defined.size(), 4u);
  for (int code = 0; code < 256; ++code) {
    const auto it = defined.find(code);
    const std::string expected = it == defined.end() ? "UNKNOWN" : it->second;
    EXPECT_EQ(hand_ik::node::labellingName(static_cast<std::uint8_t>(code)), expected)
        << "code " << code;
  }
  const std::pair<hand::LabelStatus, const char*> cases[] = {
      {hand::LabelStatus::kTracking, "LABELS_TRACKED"},
      {hand::LabelStatus::kAcquired, "LABELS_ACQUIRED"},
      {hand::LabelStatus::kLost, "LABELS_LOST"}};
  for (const auto& [status, name] : cases)
    EXPECT_STREQ(hand_ik::node::labellingName(hand_ik::node::labellingCode(status)), name);
}

TEST(StatusNames, EveryFrameStatusMapsToTheConstantOfItsName) {
  const std::pair<hand::FrameStatus, const char*> cases[] = {
      {hand::FrameStatus::kOk, "OK"},
      {hand::FrameStatus::kPredicted, "PREDICTED"},
      {hand::FrameStatus::kHold, "HOLD"},
      {hand::FrameStatus::kReset, "RESET"},
      {hand::FrameStatus::kInvalid, "INVALID"}};
  for (const auto& [status, name] : cases) {
    EXPECT_STREQ(handStatusName(handStatusCode(status)), name);
  }
}

TEST(StatusNames, EverySolverStatusMapsToTheConstantOfItsName) {
  const std::pair<fabrik::Status, const char*> cases[] = {
      {fabrik::Status::kConverged, "CONVERGED"},
      {fabrik::Status::kUnreachable, "UNREACHABLE"},
      {fabrik::Status::kMaxIterations, "MAX_ITERATIONS"},
      {fabrik::Status::kStalled, "STALLED"},
      {fabrik::Status::kTimeBudgetExceeded, "TIME_BUDGET"},
      {fabrik::Status::kInvalidInput, "INVALID"}};
  for (const auto& [status, name] : cases) {
    hand::FingerResult r;
    r.status = status;
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kOk)), name);
    // A predicted or blending finger says so whatever the solver's last status; a held or
    // invalid frame makes every finger INVALID.
    // A solved finger whose published tip a limit holds off its marker says which limit.
    r.constrained = true;
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kOk)), "CONSTRAINED");
    // Markers that the bone-marker fit cannot reconcile with the model say so first.
    r.misfit = true;
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kOk)), "MISFIT");
    r.misfit = false;
    r.constrained = false;
    r.lagging = true;
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kOk)), "LAGGING");
    // A finger gliding back from a prediction: LAGGING off its marker, else its solver's.
    r.blending = true;
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kOk)), "LAGGING");
    r.lagging = false;
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kOk)), name);
    r.lagging = true;
    r.predicted = true;
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kPredicted)), "PREDICTED");
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kHold)), "INVALID");
    EXPECT_STREQ(fingerStatusName(fingerStatusCode(r, hand::FrameStatus::kInvalid)), "INVALID");
  }
}

}  // namespace
