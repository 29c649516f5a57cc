// hand_ik_make_urdf: writes the URDF of an anthropometric human hand (hand_ik::hand).
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <set>
#include <string>

#include "hand_ik/hand/urdf_generator.hpp"

namespace {

constexpr const char* kUsage =
    "Usage: hand_ik_make_urdf [--side right|left] [--hand-length M] [--hand-breadth M]\n"
    "                         [--middle-marker-slide X,Y,Z] [-o FILE]\n"
    "\n"
    "Writes the URDF of a human hand scaled from hand length (wrist crease to the tip of\n"
    "the middle finger) and hand breadth (across the metacarpal heads), with the\n"
    "proportions of Buchholz, Armstrong & Goldstein (1992) and joint limits from the\n"
    "physiology literature (see docs/hand_model.md). Includes visual capsules and the marker\n"
    "links of both layouts (seed: marker_hand_root/palm_radial/palm_ulnar; glove:\n"
    "marker_hand_top/hand_left/hand_right, marker_<finger>_middle) and marker_<finger>_tip.\n"
    "\n"
    "  --side right|left   handedness (default right); left is the mirror image (y -> -y)\n"
    "  --hand-length M     metres (default 0.19)\n"
    "  --hand-breadth M    metres (default 0.085)\n"
    "  --middle-marker-slide X,Y,Z  skin slide of every marker_<finger>_middle, mm per\n"
    "                      radian of the joint moving its bone, in the bone's frame (x\n"
    "                      along the bone, y the joint's axis, z dorsal; right-hand\n"
    "                      geometry, mirrored for left): <hand_ik_skin_slide/> (default none)\n"
    "  -o FILE             output file (default: standard output)\n"
    "  -h, --help          this text\n"
    "\n"
    "The shipped config/urdf/hand_{right,left}.urdf are this tool's output with defaults.\n";

double parseMetres(const std::string& flag, const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty()) {
    std::cerr << "hand_ik_make_urdf: " << flag << " needs a number in metres, got '" << text
              << "'\n";
    std::exit(2);
  }
  return v;
}

/// "X,Y,Z" in mm/rad -> m/rad; exits with a message naming the flag on anything else.
Eigen::Vector3d parseSlide(const std::string& flag, const std::string& text) {
  Eigen::Vector3d v;
  const char* p = text.c_str();
  bool ok = true;
  for (int k = 0; k < 3 && ok; ++k) {
    char* end = nullptr;
    v[k] = std::strtod(p, &end);
    ok = end != p && std::isfinite(v[k]);
    p = end;
    if (ok && k < 2) ok = *p++ == ',';
  }
  if (!ok || *p != '\0') {
    std::cerr << "hand_ik_make_urdf: " << flag << " needs X,Y,Z in mm/rad, got '" << text << "'\n";
    std::exit(2);
  }
  return v * 1e-3;
}

}  // namespace

int main(int argc, char** argv) {
  using hand_ik::hand::Side;
  Side side = Side::kRight;
  double length = hand_ik::hand::kDefaultHandLength;
  double breadth = hand_ik::hand::kDefaultHandBreadth;
  Eigen::Vector3d slide = Eigen::Vector3d::Zero();
  std::string output;
  std::set<std::string> given;  // options seen: one given twice is a bad command line
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "hand_ik_make_urdf: " << a << " needs a value\n" << kUsage;
        std::exit(2);
      }
      return argv[++i];
    };
    if (a.size() > 1 && a[0] == '-' && !given.insert(a == "-o" ? "--output" : a).second) {
      std::cerr << "hand_ik_make_urdf: option '" << (a == "-o" ? "--output" : a)
                << "' given twice (give it once)\n";
      return 2;
    }
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--side") {
      const std::string s = value();
      if (s == "right") {
        side = Side::kRight;
      } else if (s == "left") {
        side = Side::kLeft;
      } else {
        std::cerr << "hand_ik_make_urdf: --side must be right or left, got '" << s << "'\n";
        return 2;
      }
    } else if (a == "--hand-length") {
      length = parseMetres(a, value());
    } else if (a == "--hand-breadth") {
      breadth = parseMetres(a, value());
    } else if (a == "--middle-marker-slide") {
      slide = parseSlide(a, value());
    } else if (a == "-o" || a == "--output") {
      output = value();
    } else {
      std::cerr << "hand_ik_make_urdf: unknown argument '" << a << "'\n" << kUsage;
      return 2;
    }
  }
  std::string urdf;
  try {
    hand_ik::hand::HandDimensions dims = hand_ik::hand::anthropometricDimensions(length, breadth);
    for (hand_ik::hand::FingerDimensions& f : dims.finger) f.middle_marker_slide = slide;
    urdf = hand_ik::hand::makeHandUrdf(dims, side);
  } catch (const std::exception& e) {
    std::cerr << "hand_ik_make_urdf: " << e.what() << "\n";
    return 1;
  }
  if (output.empty()) {
    std::cout << urdf;
    return 0;
  }
  std::ofstream out(output);
  out << urdf;
  if (!out) {
    std::cerr << "hand_ik_make_urdf: cannot write '" << output << "'\n";
    return 1;
  }
  return 0;
}
