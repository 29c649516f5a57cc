#pragma once
// The shipped retargeting mappings and the robot URDFs the tests run them on.
//   mia:     the Mia hand's own URDF from the shared test data (not in the repository):
//            $HAND_IK_ROBOT_HANDS/mia_hand_description/urdf/mia_hand.urdf, default
//            <source>/../shared/data/robot_hands; tests skip, saying so, when it is absent.
//   shadow:  test/data/retarget/shadow_hand_stand_in.urdf, a kinematic stand-in with
//            sr_description's link and joint names (not the Shadow Hand's geometry).
//   allegro: test/data/retarget/allegro_hand_stand_in.urdf, likewise for the Allegro hand.

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

namespace hand_ik::retarget::test {

struct HandCase {
  std::string name;
  std::string urdf;
  std::string mapping;
  bool opposes{true};  ///< thumb able to meet the index: the pinch goal applies
};

inline std::string sourceDir() {
  return HAND_IK_SOURCE_DIR;
}

inline std::string robotHandsDir() {
  const char* env = std::getenv("HAND_IK_ROBOT_HANDS");
  return env != nullptr ? std::string(env) : sourceDir() + "/../shared/data/robot_hands";
}

inline bool fileExists(const std::string& path) {
  return std::ifstream(path).good();
}

inline std::vector<HandCase> shippedHands() {
  return {
      {"mia", robotHandsDir() + "/mia_hand_description/urdf/mia_hand.urdf",
       sourceDir() + "/config/retarget/mia_hand.yaml", true},
      {"shadow", sourceDir() + "/test/data/retarget/shadow_hand_stand_in.urdf",
       sourceDir() + "/config/retarget/shadow_hand.yaml", true},
      {"allegro", sourceDir() + "/test/data/retarget/allegro_hand_stand_in.urdf",
       sourceDir() + "/config/retarget/allegro_hand.yaml", true},
  };
}

}  // namespace hand_ik::retarget::test
