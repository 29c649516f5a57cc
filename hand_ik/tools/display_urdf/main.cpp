// hand_ik_display_urdf: a robot URDF for display only, its colours lifted for rviz's dark
// background. Writes the URDF to stdout with every <material> colour's rgb mapped to
// L + (1 - L) * rgb (L = --lift, default 0.35: black becomes a mid grey, white stays white,
// the materials' order of lightness is kept) and every <visual> without a material given a
// grey one. Nothing else changes: the kinematics are the file's. retarget.launch loads its
// output as /robot/robot_description_display for rviz; the retargeter and
// robot_state_publisher read the user's URDF as it is.
//
// Usage: hand_ik_display_urdf ROBOT.urdf [--lift L] > display.urdf
#include <tinyxml2.h>

#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>

namespace {

int usage(int code) {
  std::fprintf(code == 0 ? stdout : stderr,
               "hand_ik_display_urdf: a robot URDF for display, colours lifted for rviz.\n"
               "Usage: hand_ik_display_urdf ROBOT.urdf [--lift L] > display.urdf\n"
               "  --lift L  rgb -> L + (1 - L) * rgb for every material colour, 0 <= L <= 1\n"
               "            (default 0.35); visuals without a material get grey\n");
  return code;
}

void liftColours(tinyxml2::XMLElement* e, double lift) {
  for (; e != nullptr; e = e->NextSiblingElement()) {
    if (std::string(e->Name()) == "color" && e->Attribute("rgba") != nullptr) {
      std::istringstream in(e->Attribute("rgba"));
      double c[4] = {0.0, 0.0, 0.0, 1.0};
      in >> c[0] >> c[1] >> c[2] >> c[3];
      char text[96];
      std::snprintf(text, sizeof text, "%.4f %.4f %.4f %.4f", lift + (1.0 - lift) * c[0],
                    lift + (1.0 - lift) * c[1], lift + (1.0 - lift) * c[2], c[3]);
      e->SetAttribute("rgba", text);
    }
    if (std::string(e->Name()) == "visual" && e->FirstChildElement("material") == nullptr) {
      tinyxml2::XMLElement* m = e->InsertNewChildElement("material");
      m->SetAttribute("name", "hand_ik_display_grey");
      m->InsertNewChildElement("color")->SetAttribute("rgba", "0.6 0.6 0.6 1");
      continue;  // already lifted
    }
    liftColours(e->FirstChildElement(), lift);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string path;
  double lift = 0.35;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") return usage(0);
    if (a == "--lift" && i + 1 < argc) {
      char* end = nullptr;
      lift = std::strtod(argv[++i], &end);
      if (end == argv[i] || *end != '\0' || !(lift >= 0.0 && lift <= 1.0)) {
        std::fprintf(stderr, "hand_ik_display_urdf: --lift must be a number in [0, 1]\n");
        return 2;
      }
    } else if (path.empty() && a.rfind("--", 0) != 0) {
      path = a;
    } else {
      std::fprintf(stderr, "hand_ik_display_urdf: unknown argument '%s'\n", argv[i]);
      return usage(2);
    }
  }
  if (path.empty()) return usage(2);
  tinyxml2::XMLDocument doc;
  if (doc.LoadFile(path.c_str()) != tinyxml2::XML_SUCCESS) {
    std::fprintf(stderr, "hand_ik_display_urdf: %s: %s\n", path.c_str(), doc.ErrorStr());
    return 2;
  }
  tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) {
    std::fprintf(stderr, "hand_ik_display_urdf: %s: no <robot> element\n", path.c_str());
    return 2;
  }
  liftColours(robot->FirstChildElement(), lift);
  tinyxml2::XMLPrinter printer;
  doc.Print(&printer);
  std::fputs(printer.CStr(), stdout);
  return 0;
}
