// End to end, as a user runs it: recordings rewritten by hand_ik_stream and replayed with
// `rosbag play` through the real node (scripts/replay), against the same recordings
// replayed as labelled frames.
//  - The real recording (hand_ik_import), its 21 labels stripped, shuffled per frame, 5 ghost
//    points a frame, as sensor_msgs/PointCloud2 (~input_type point_cloud2): the joint states
//    must equal the labelled replay's (to float32 rounding) in >= 99 % of frames.
//  - A simulated 400 Hz recording with label swaps of 1-100 frames between any two markers,
//    under ~input/relabel: the joint states must equal those of the recording without swaps
//    in >= 99 % of frames, and never differ for more than one frame in a row.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "../unit/tools/real_recording.hpp"
#include "run_command.hpp"

namespace fs = std::filesystem;

namespace {

using hand_ik::test::run;
using hand_ik::test::workspace;

struct Comparison {
  long frames_a{0}, frames_b{0}, common{0}, equal{0}, longest_run{0};
  double largest{0.0};
};

/// Joint states of two output bags by stamp: frames within `tol` rad on every joint.
Comparison compare(const fs::path& dir, const fs::path& a, const fs::path& b, double tol) {
  const fs::path script = dir / "compare.py";
  {
    std::ofstream f(script);
    f << "import rosbag, sys\n"
         "def js(p):\n"
         "    return {m.header.stamp.to_nsec(): m.position for _, m, _ in\n"
         "            rosbag.Bag(p).read_messages(topics=['/joint_states'])}\n"
         "a, b = js(sys.argv[1]), js(sys.argv[2])\n"
         "tol = float(sys.argv[3])\n"
         "common = sorted(set(a) & set(b))\n"
         "worst = 0.0; equal = 0; run = 0; longest = 0\n"
         "for s in common:\n"
         "    d = max(abs(x - y) for x, y in zip(a[s], b[s]))\n"
         "    worst = max(worst, d)\n"
         "    if d <= tol: equal += 1; run = 0\n"
         "    else: run += 1; longest = max(longest, run)\n"
         "print(len(a), len(b), len(common), equal, longest, worst)\n";
  }
  std::string out;
  Comparison c;
  EXPECT_EQ(run("/usr/bin/python3 '" + script.string() + "' '" + a.string() + "' '" + b.string() +
                    "' " + std::to_string(tol),
                &out),
            0);
  std::istringstream s(out.substr(out.find_last_of('\n', out.size() - 2) + 1));
  s >> c.frames_a >> c.frames_b >> c.common >> c.equal >> c.longest_run >> c.largest;
  return c;
}

class UnlabelledReplay : public ::testing::Test {
 protected:
  void SetUp() override {
    ws_ = fs::canonical(workspace());
    src_ = fs::canonical(ws_ / "src/hand_ik");
    bin_ = (ws_ / "devel/lib/hand_ik/").string();
    dir_ = fs::temp_directory_path() / ("hand_ik_unlabelled_" + std::to_string(getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  /// scripts/replay IN OUT with the node's config plus `extra` YAML lines.
  bool replay(const fs::path& in, const fs::path& out, const std::string& args,
              const std::string& extra) {
    const fs::path config = dir_ / (out.stem().string() + ".yaml");
    {
      std::ifstream base(src_ / "config/hand_ik.yaml");
      std::ofstream f(config);
      f << base.rdbuf() << "\n" << extra << "\n";
    }
    return run("HAND_IK_WS='" + ws_.string() + "' bash '" + (src_ / "scripts/replay").string() +
               "' '" + in.string() + "' '" + out.string() + "' " + args + " --config '" +
               config.string() + "'") == 0;
  }
  fs::path ws_, src_, dir_;
  std::string bin_;
};

TEST_F(UnlabelledReplay, RealRecordingAsAPointCloudWithGhosts) {
  const std::string rec = hand_ik::test::realRecordingPath();
  if (rec.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const std::string args = "--layout glove --urdf '" +
                           (src_ / "config/urdf/hand_right_qualisys_subject.urdf").string() + "'";
  ASSERT_EQ(
      run(bin_ + "hand_ik_import '" + rec + "' -o '" + (dir_ / "glove.bag").string() + "' --quiet"),
      0);
  ASSERT_EQ(run(bin_ + "hand_ik_stream '" + (dir_ / "glove.bag").string() + "' -o '" +
                (dir_ / "cloud.bag").string() +
                "' --unlabel --shuffle --ghosts 5 --output-type point_cloud2 --seed 3"),
            0);
  ASSERT_TRUE(replay(dir_ / "glove.bag", dir_ / "out_labelled.bag", args, ""));
  ASSERT_TRUE(replay(dir_ / "cloud.bag", dir_ / "out_cloud.bag", args, "input_type: point_cloud2"));
  // 1e-4 rad moves a joint centre 10 cm out by 0.01 mm; the cloud's float32 points cost less.
  const Comparison c = compare(dir_, dir_ / "out_labelled.bag", dir_ / "out_cloud.bag", 1e-4);
  std::printf(
      "real recording as PointCloud2 with 5 ghosts: %ld of %ld frames equal to the "
      "labelled replay's (largest difference %.3g rad)\n",
      c.equal, c.common, c.largest);
  EXPECT_EQ(c.frames_a, 3000);
  EXPECT_EQ(c.frames_b, 3000);
  EXPECT_GE(static_cast<double>(c.equal), 0.99 * 3000);
}

TEST_F(UnlabelledReplay, LabelSwapsRepairedAt400Hz) {
  const std::string markers = (src_ / "config/markers_seed.yaml").string();
  ASSERT_EQ(run(bin_ + "hand_ik_sim -o '" + (dir_ / "clean.bag").string() +
                "' --motion all --duration 6 --rate 400 --noise 0.5 --seed 5 --quiet --markers '" +
                markers + "'"),
            0);
  std::string out;
  ASSERT_EQ(run(bin_ + "hand_ik_stream '" + (dir_ / "clean.bag").string() + "' -o '" +
                    (dir_ / "swapped.bag").string() +
                    "' --swap-probability 0.02 --swap-length 1-100 --seed 8",
                &out),
            0);
  ASSERT_TRUE(replay(dir_ / "clean.bag", dir_ / "out_clean.bag", "--layout seed", ""));
  ASSERT_TRUE(replay(dir_ / "swapped.bag", dir_ / "out_swapped.bag", "--layout seed",
                     "input:\n  relabel: true"));
  const Comparison c = compare(dir_, dir_ / "out_clean.bag", dir_ / "out_swapped.bag", 1e-9);
  std::printf(
      "400 Hz with swaps under relabel: %ld of %ld frames equal to the run without "
      "swaps, longest run of differing frames %ld\n",
      c.equal, c.common, c.longest_run);
  EXPECT_NE(out.find(" label swaps ("), std::string::npos);
  EXPECT_GT(c.common, 2300);
  EXPECT_GE(static_cast<double>(c.equal), 0.99 * static_cast<double>(c.common));
  EXPECT_LE(c.longest_run, 1);
}

}  // namespace
