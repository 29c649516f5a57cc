// hand_ik_rviz: the rviz config it gives rviz puts the hand's RobotModel (the displays
// reading robot_description), the TF display's named frames and the view that follows the
// hand under ~frame_prefix; it leaves the other displays and the fixed frame alone, passes
// an empty prefix through unchanged, and refuses by name what is not a prefix or not an
// rviz config. The launch files start rviz through it with their frame_prefix (roslaunch
// --args: the command line the launch would run).
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

#include "../../integration/run_command.hpp"

namespace {

using hand_ik::test::run;

const std::string kTool = HAND_IK_RVIZ_TOOL;
const std::string kConfig = std::string(HAND_IK_SOURCE_DIR) + "/config/";

std::string fileText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

/// The value of `key` in each display block of class `cls` ("" where it has none), in order.
std::vector<std::string> valuesIn(const std::string& text, const std::string& cls,
                                  const std::string& key) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    const auto dash = line.find("- Class: ");
    if (dash != std::string::npos) {
      inside = line.substr(dash + 9) == cls;
      if (inside) out.emplace_back();
      continue;
    }
    const auto at = line.find(key + ": ");
    if (inside && at != std::string::npos && line.find_first_not_of(' ') == at)
      out.back() = line.substr(at + key.size() + 2);
  }
  return out;
}

TEST(RvizTool, PrefixesTheHandsRobotModelAndTfFrames) {
  std::string out;
  ASSERT_EQ(run(kTool + " " + kConfig + "hand_ik.rviz --prefix=right/ --print", &out), 0);
  EXPECT_EQ(valuesIn(out, "rviz/RobotModel", "TF Prefix"), std::vector<std::string>{"right"});
  EXPECT_EQ(valuesIn(out, "rviz/RobotModel", "Robot Description"),
            std::vector<std::string>{"robot_description"});
  EXPECT_EQ(count(out, "right/hand_root:"), 1) << "the TF display's enabled frame";
  EXPECT_EQ(count(out, " hand_root:"), 0);
  EXPECT_EQ(valuesIn(out, "rviz/MarkerArray", "Marker Topic"),
            std::vector<std::string>{"/hand_ik/skeleton"});
  EXPECT_EQ(count(out, "Fixed Frame: mocap"), 1) << "the mocap frame is not the hand's";
  EXPECT_EQ(count(out, "Target Frame: right/hand_root"), 1) << "the view follows the hand";
  EXPECT_EQ(count(out, "Reference Frame: <Fixed Frame>"), 1) << "the grid stays on the fixed frame";
}

TEST(RvizTool, OnlyTheHumanHandInTheRetargetConfig) {
  std::string out;
  ASSERT_EQ(run(kTool + " " + kConfig + "retarget.rviz --prefix=left --print", &out), 0);
  EXPECT_EQ(valuesIn(out, "rviz/RobotModel", "Robot Description"),
            (std::vector<std::string>{"robot_description", "robot/robot_description_display"}));
  EXPECT_EQ(valuesIn(out, "rviz/RobotModel", "TF Prefix"), (std::vector<std::string>{"left", ""}))
      << "the robot hand's frames are robot_state_publisher's, not hand_ik's";
}

TEST(RvizTool, EmptyPrefixGivesTheConfigAsItIs) {
  std::string out;
  ASSERT_EQ(run(kTool + " " + kConfig + "hand_ik.rviz --prefix= --print", &out), 0);
  EXPECT_EQ(out, fileText(kConfig + "hand_ik.rviz"));
}

TEST(RvizTool, RefusesByName) {
  std::string out;
  EXPECT_EQ(run(kTool + " " + kConfig + "hand_ik.rviz '--prefix=a b' --print", &out), 2);
  EXPECT_NE(out.find("--prefix 'a b'"), std::string::npos) << out;
  EXPECT_EQ(run(kTool + " /nonexistent/x.rviz --prefix=right/ --print", &out), 2);
  EXPECT_NE(out.find("/nonexistent/x.rviz"), std::string::npos) << out;
  EXPECT_EQ(run(kTool + " " + kConfig + "markers_seed.yaml --prefix=right/ --print", &out), 2)
      << "a YAML file that is no rviz config";
}

TEST(RvizTool, LaunchFilesStartRvizThroughItWithTheirPrefix) {
  std::string out;
  // In this workspace's environment (roslaunch finds hand_ik and its executables there).
  const std::string setup = (hand_ik::test::workspace() / "devel/setup.bash").string();
  ASSERT_EQ(run("bash -c 'source " + setup +
                    " && roslaunch --args rviz hand_ik hand_ik.launch rviz:=true "
                    "frame_prefix:=right/'",
                &out),
            0);
  EXPECT_NE(out.find("hand_ik_rviz"), std::string::npos) << out;
  EXPECT_NE(out.find("hand_ik.rviz --prefix=right/"), std::string::npos) << out;
}

}  // namespace
