// hand_ik_stream: a marker bag (hand_ik_sim's or hand_ik_import's) as real drivers send it:
// unlabelled and shuffled, with ghosts and body markers, a second hand merged in, label
// swaps of any length; as MarkerArray, PointCloud or PointCloud2. See docs/tools.md.
#include <filesystem>
#include <iostream>
#include <sstream>

#include "common/cli.hpp"
#include "common/stream.hpp"
#include "common/urdf_tree.hpp"

int main(int argc, char** argv) {
  using namespace hand_ik;
  tools::ArgParser args(
      "hand_ik_stream", "INPUT.bag -o OUTPUT.bag [options]",
      "Rewrites the MarkerArray topic of a bag as a mocap driver may deliver it: labels\n"
      "stripped (--unlabel), order shuffled per frame (--shuffle), ghost points uniform in a\n"
      "cube around the markers (--ghosts), body markers along a forearm (--body), the same\n"
      "topic of a second bag merged in frame by frame (--merge: both hands in one stream),\n"
      "label swaps of random length between two labelled markers (--swap-probability), and\n"
      "written as hand_ik_msgs/MarkerArray, sensor_msgs/PointCloud or PointCloud2\n"
      "(--output-type). Every other topic is copied (the merged bag's under --merge-ns).\n"
      "Seeded: the same seed gives the same bag.");
  args.addPositional("INPUT", "the bag to read");
  args.addOption("output", "FILE", "the bag to write", "", true);
  args.addShort('o', "output");
  args.addOption("topic", "TOPIC", "the MarkerArray topic", "/markers");
  args.addOption("output-type", "hand_ik_msgs|point_cloud|point_cloud2", "message type written",
                 "hand_ik_msgs");
  args.addFlag("unlabel", "empty every label (occluded markers dropped)");
  args.addFlag("shuffle", "permute the markers of each frame");
  args.addOption("ghosts", "N", "ghost points per frame", "0");
  args.addOption("ghost-box", "M", "edge of the ghosts' cube around the markers' centroid (m)",
                 "1.0");
  args.addOption("body", "N", "body markers along a forearm behind the hand", "0");
  args.addOption("merge", "BAG", "a second bag whose markers join each frame (frame by frame)");
  args.addOption("merge-ns", "NS", "namespace for the merged bag's other topics", "/other");
  args.addOption("merge-label-prefix", "TEXT", "prefix of the merged markers' labels", "other/");
  args.addOption("merge-offset", "X,Y,Z", "added to the merged markers' positions (m)", "0,0,0");
  args.addOption("swap-probability", "P", "per frame: chance a label swap starts", "0");
  args.addOption("swap-length", "MIN-MAX", "frames a swap lasts, uniform", "1-100");
  args.addOption("seed", "N", "random seed", "1");
  args.addFlag("overwrite", "replace OUTPUT if it exists");
  args.setEpilog(
      "Examples:\n"
      "  hand_ik_import qualisys_right_hand_glove.tsv -o glove.bag\n"
      "  hand_ik_stream glove.bag -o glove_unlabelled.bag --unlabel --shuffle --ghosts 5\n"
      "  hand_ik_sim -o right.bag --side right; hand_ik_sim -o left.bag --side left\n"
      "  hand_ik_stream right.bag -o both.bag --merge left.bag --unlabel --shuffle "
      "--output-type point_cloud2");
  try {
    if (!args.parse(argc, argv, std::cout)) return 0;
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_stream: " << e.what() << "\n";
    return 2;
  }
  try {
    tools::StreamOptions o;
    o.unlabel = args.flag("unlabel");
    o.shuffle = args.flag("shuffle");
    o.ghosts = static_cast<int>(args.integer("ghosts"));
    o.ghost_box = args.number("ghost-box");
    o.body = static_cast<int>(args.integer("body"));
    o.swap_probability = args.number("swap-probability");
    o.merge_label_prefix = args.value("merge-label-prefix");
    {
      const std::string text = args.value("merge-offset");
      std::istringstream s(text);
      char c1 = 0, c2 = 0;
      if (!(s >> o.merge_offset[0] >> c1 >> o.merge_offset[1] >> c2 >> o.merge_offset[2]) ||
          c1 != ',' || c2 != ',')
        throw tools::UsageError("--merge-offset must be X,Y,Z (metres), got '" + text + "'");
    }
    o.seed = static_cast<std::uint64_t>(args.integer("seed"));
    {
      const std::string len = args.value("swap-length");
      char dash = 0;
      std::istringstream s(len);
      if (!(s >> o.swap_min_length)) throw tools::UsageError("--swap-length must be MIN-MAX");
      if (s >> dash) {
        if (dash != '-' || !(s >> o.swap_max_length))
          throw tools::UsageError("--swap-length must be MIN-MAX, got '" + len + "'");
      } else {
        o.swap_max_length = o.swap_min_length;
      }
    }
    const std::string type = args.value("output-type");
    tools::StreamOutput out_type = tools::StreamOutput::kMarkerArray;
    if (type == "point_cloud")
      out_type = tools::StreamOutput::kPointCloud;
    else if (type == "point_cloud2")
      out_type = tools::StreamOutput::kPointCloud2;
    else if (type != "hand_ik_msgs")
      throw tools::UsageError("--output-type must be hand_ik_msgs, point_cloud or point_cloud2");
    const std::string output = args.value("output");
    if (std::filesystem::exists(output) && !args.flag("overwrite")) {
      std::cerr << "hand_ik_stream: '" << output << "' exists (use --overwrite)\n";
      return 1;
    }
    const auto summary =
        tools::transformBag(o, args.value("INPUT"), output, args.value("topic"), out_type,
                            args.has("merge") ? args.value("merge") : "", args.value("merge-ns"));
    std::cout << "hand_ik_stream: " << summary.frames << " frames, " << summary.swaps
              << " label swaps (" << summary.swapped_samples << " swapped samples) -> " << output
              << "\n";
  } catch (const tools::UsageError& e) {
    std::cerr << "hand_ik_stream: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "hand_ik_stream: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
