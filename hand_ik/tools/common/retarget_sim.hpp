#pragma once
// Simulated human hands for the retargeting tests and benchmark (header only): the simulator's
// minimum-jerk motions (hand_ik_sim's core, tools::Trajectory) of the shipped human URDF,
// and the ground-truth joint centres of every frame (the simulator's own forward
// kinematics, tools::UrdfTree), as the retargeter reads a tracked hand.

#include <random>
#include <string>
#include <vector>

#include "common/sim.hpp"
#include "common/urdf_tree.hpp"
#include "hand_ik/retarget/retargeter.hpp"

namespace hand_ik::tools {

/// Frames of `motions` ("fist", "pinch", ...; tools::parseMotions) at `rate` Hz for
/// `duration` s, wrist moving as the simulator moves it. `pinch_gap`: the simulator's
/// tip-link distance at pinch contact, m.
inline std::vector<retarget::HumanHand> simulatedHands(const std::string& source_dir,
                                                       const std::string& motions, double duration,
                                                       double rate = 100.0, std::uint64_t seed = 3,
                                                       double pinch_gap = 0.015) {
  tools::SimOptions opt;
  opt.urdf = source_dir + "/config/urdf/hand_right.urdf";
  opt.marker_map = source_dir + "/config/markers_seed.yaml";
  opt.motions = tools::parseMotions(motions);
  opt.duration = duration;
  opt.rate = rate;
  opt.seed = seed;
  opt.pinch.gap = pinch_gap;
  tools::validate(opt);
  const tools::UrdfTree tree = tools::UrdfTree::fromFile(opt.urdf);
  const tools::HandLayout layout = tools::HandLayout::fromTree(tree);
  std::mt19937_64 rng(opt.seed);
  const tools::Trajectory trajectory(tree, opt, rng);
  std::vector<retarget::HumanHand> out;
  std::vector<double> q;
  std::vector<Eigen::Isometry3d> poses;
  const int frames = static_cast<int>(duration * rate);
  for (int i = 0; i < frames; ++i) {
    Eigen::Isometry3d wrist;
    trajectory.sample(i / rate, q, wrist);
    tree.forwardKinematics(q, wrist, poses);
    retarget::HumanHand h;
    h.palm = poses[static_cast<std::size_t>(layout.root_link)];
    for (int f = 0; f < retarget::kFingers; ++f) {
      for (int k = 0; k < 4; ++k) {
        h.keypoint[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] =
            poses[static_cast<std::size_t>(layout.fingers[static_cast<std::size_t>(f)]
                                               .centre[static_cast<std::size_t>(k)])]
                .translation();
      }
    }
    h.valid = true;
    out.push_back(h);
  }
  return out;
}

}  // namespace hand_ik::tools
