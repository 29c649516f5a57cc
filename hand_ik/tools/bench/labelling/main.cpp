// hand_ik_bench_labelling: the labeller's cost per frame. The real recording's markers (hand
// and body, 21) with their labels stripped, shuffled per frame, plus ghost points up to
// --points per frame; Labeller::label + Labeller::observe timed over every frame, against
// Tracker::update on the same (labelled) frames in the same run. Also the acquisition (a
// frame labelled from no track). Prints medians over the repeats.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "common/urdf_tree.hpp"
#include "hand_ik/hand/labelling.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "hand_ik/io/mocap_file.hpp"

namespace {

constexpr const char* kUsage =
    "Usage: hand_ik_bench_labelling [--recording FILE.tsv] [--urdf FILE] [--markers FILE]\n"
    "                               [--points N] [--repeats N]\n"
    "Times Labeller::label + observe per frame on the recording's markers (labels stripped,\n"
    "shuffled, ghost points added up to N points a frame, default 30) against Tracker::update\n"
    "on the same frames, same run; and the acquisition of the hand from no track. Defaults:\n"
    "$HAND_IK_REAL_RECORDING, else ../shared/data/qualisys_right_hand_glove.tsv beside the\n"
    "source tree, else /work/shared/data/...; the subject URDF and config/markers_glove.yaml.\n";

template <typename F>
double median(F&& once, int repeats) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) t.push_back(once());
  std::nth_element(t.begin(), t.begin() + repeats / 2, t.end());
  return t[static_cast<std::size_t>(repeats / 2)];
}

}  // namespace

int main(int argc, char** argv) {
  using namespace hand_ik::hand;
  std::string recording = hand_ik::tools::defaultRealRecordingPath();
  std::string urdf = HAND_IK_CONFIG_DIR "/urdf/hand_right_qualisys_subject.urdf";
  std::string markers = HAND_IK_CONFIG_DIR "/markers_glove.yaml";
  int points = 30, repeats = 11;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--recording" && i + 1 < argc) {
      recording = argv[++i];
    } else if (a == "--urdf" && i + 1 < argc) {
      urdf = argv[++i];
    } else if (a == "--markers" && i + 1 < argc) {
      markers = argv[++i];
    } else if (a == "--points" && i + 1 < argc) {
      points = std::clamp(std::atoi(argv[++i]), 1, kMaxPoints);
    } else if (a == "--repeats" && i + 1 < argc) {
      repeats = std::max(1, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr, "hand_ik_bench_labelling: bad argument '%s'\n%s", a.c_str(), kUsage);
      return 2;
    }
  }
  try {
    const hand_ik::io::Recording rec = hand_ik::io::readMocapFile(recording);
    const HandModel model = HandModel::fromUrdfFile(urdf, loadMarkerMap(markers));
    std::vector<int> column;
    for (int m = 0; m < model.markerCount(); ++m) {
      const auto c = rec.findLabel(model.markerLabel(m));
      column.push_back(c ? static_cast<int>(*c) : -1);
    }
    // Frames: labelled (for the tracker) and unlabelled (for the labeller).
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> box(-0.5, 0.5);
    std::vector<MarkerFrame> labelled(rec.frames.size());
    std::vector<PointFrame> clouds(rec.frames.size());
    double mean_points = 0.0;
    for (std::size_t k = 0; k < rec.frames.size(); ++k) {
      const hand_ik::io::Frame& f = rec.frames[k];
      labelled[k].stamp = f.time;
      for (int m = 0; m < model.markerCount(); ++m) {
        const int c = column[static_cast<std::size_t>(m)];
        labelled[k].visible[m] = c >= 0 && !f.markers[static_cast<std::size_t>(c)].occluded;
        if (labelled[k].visible[m])
          labelled[k].position[m] = f.markers[static_cast<std::size_t>(c)].position;
      }
      std::vector<Eigen::Vector3d> pts;
      for (const auto& s : f.markers)
        if (!s.occluded) pts.push_back(s.position);
      const Eigen::Vector3d centre = pts.empty() ? Eigen::Vector3d::Zero() : pts.front();
      while (static_cast<int>(pts.size()) < points)
        pts.push_back(centre + Eigen::Vector3d(box(rng), box(rng), box(rng)));
      std::shuffle(pts.begin(), pts.end(), rng);
      PointFrame& pf = clouds[k];
      pf.stamp = f.time;
      pf.count = std::min(static_cast<int>(pts.size()), kMaxPoints);
      for (int i = 0; i < pf.count; ++i) {
        pf.position[i] = pts[static_cast<std::size_t>(i)];
        pf.given[i] = -1;
      }
      mean_points += pf.count;
    }
    mean_points /= static_cast<double>(std::max<std::size_t>(1, rec.frames.size()));
    // The tracker's poses on the labelled frames (what observe receives in the node).
    std::vector<HandPose> poses;
    {
      Tracker tracker(model, TrackerParams{});
      for (const auto& f : labelled) poses.push_back(tracker.update(f));
    }
    const double n = static_cast<double>(rec.frames.size());
    Labeller labeller(model, LabellerParams{});
    Tracker tracker(model, TrackerParams{});
    MarkerFrame out;
    int acquisitions = 0;
    // The two passes alternate, so that the machine's load changes both alike; the ratio is
    // the median of the per-round ratios.
    auto label_pass = [&] {
      labeller.reset();
      const auto a = std::chrono::steady_clock::now();
      for (std::size_t k = 0; k < clouds.size(); ++k) {
        if (labeller.label(clouds[k], out).status == LabelStatus::kAcquired) ++acquisitions;
        labeller.observe(poses[k]);
      }
      const auto b = std::chrono::steady_clock::now();
      return std::chrono::duration<double, std::micro>(b - a).count() / n;
    };
    auto tracker_pass = [&] {
      tracker.reset();
      const auto a = std::chrono::steady_clock::now();
      for (const auto& f : labelled) (void)tracker.update(f);
      const auto b = std::chrono::steady_clock::now();
      return std::chrono::duration<double, std::micro>(b - a).count() / n;
    };
    std::vector<double> label_t, tracker_t, ratio;
    for (int r = 0; r < repeats; ++r) {
      label_t.push_back(label_pass());
      tracker_t.push_back(tracker_pass());
      ratio.push_back(label_t.back() / tracker_t.back());
    }
    auto med = [](std::vector<double> v) {
      std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
      return v[v.size() / 2];
    };
    const double label_us = med(label_t);
    const double tracker_us = med(tracker_t);
    const double acquire_us = median(
        [&] {
          double sum = 0.0;
          int count = 0;
          for (std::size_t k = 0; k < clouds.size(); k += 100, ++count) {
            labeller.reset();
            const auto a = std::chrono::steady_clock::now();
            (void)labeller.label(clouds[k], out);
            const auto b = std::chrono::steady_clock::now();
            sum += std::chrono::duration<double, std::micro>(b - a).count();
          }
          return sum / std::max(1, count);
        },
        std::max(1, repeats / 4));
    std::printf("frames: %zu, points per frame: %.1f (recording markers %zu + ghosts)\n",
                clouds.size(), mean_points, rec.labels.size());
    std::printf("labelling (label + observe), tracking:  %8.2f us per frame (median of %d)\n",
                label_us, repeats);
    std::printf("tracker update (baseline, same frames): %8.2f us per frame (median of %d)\n",
                tracker_us, repeats);
    std::printf("labelling / tracker update:             %8.2f (median of the %d rounds' ratios)\n",
                med(ratio), repeats);
    std::printf(
        "acquisition (no track, one frame):      %8.0f us (mean of 30 frames, median of %d)\n",
        acquire_us, std::max(1, repeats / 4));
    std::printf("acquisitions per pass: %d\n", acquisitions / repeats);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hand_ik_bench_labelling: %s\n", e.what());
    return 1;
  }
  return 0;
}
