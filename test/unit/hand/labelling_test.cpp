// The labeller (hand_ik/hand/labelling.hpp): the optimal assignment against brute force,
// acquisition and tracking on the real recording with its labels stripped and its points
// shuffled per frame (hand and body markers together, with and without ghost points),
// repairs of simulated label swaps, and no allocation per frame.

#include "hand_ik/hand/labelling.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <numeric>
#include <random>
#include <vector>

#include "../tools/real_recording.hpp"
#include "hand_ik/io/mocap_file.hpp"
#include "support/alloc_counter.hpp"

namespace hand_ik::hand {
namespace {

TEST(Assignment, MatchesBruteForceOnRandomMatrices) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  Assignment a;
  for (int trial = 0; trial < 200; ++trial) {
    const int rows = 1 + trial % 5;
    const int cols = rows + trial % 4;
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) a.cost(r, c) = u(rng);
    std::array<int, Assignment::kMaxRows> col{};
    const double total = a.solve(rows, cols, col.data());
    // Brute force: every injective choice of columns.
    std::vector<int> perm(static_cast<std::size_t>(cols));
    std::iota(perm.begin(), perm.end(), 0);
    double best = 1e300;
    do {
      double s = 0.0;
      for (int r = 0; r < rows; ++r) s += a.cost(r, perm[static_cast<std::size_t>(r)]);
      best = std::min(best, s);
    } while (std::next_permutation(perm.begin(), perm.end()));
    ASSERT_NEAR(total, best, 1e-9) << "trial " << trial;
    double check = 0.0;
    std::vector<bool> used(static_cast<std::size_t>(cols), false);
    for (int r = 0; r < rows; ++r) {
      ASSERT_FALSE(used[static_cast<std::size_t>(col[r])]);
      used[static_cast<std::size_t>(col[r])] = true;
      check += a.cost(r, col[r]);
    }
    EXPECT_NEAR(check, total, 1e-9);
  }
}

TEST(Assignment, RejectsSizesOutOfRange) {
  Assignment a;
  std::array<int, Assignment::kMaxRows> col{};
  EXPECT_LT(a.solve(3, 2, col.data()), 0.0);
  EXPECT_LT(a.solve(Assignment::kMaxRows + 1, Assignment::kMaxCols, col.data()), 0.0);
}

TEST(Labeller, RejectsBadParametersNamingThem) {
  const HandModel model = HandModel::fromUrdfFile("config/urdf/hand_right.urdf",
                                                  loadMarkerMap("config/markers_seed.yaml"));
  LabellerParams p;
  p.gate_distance = 0.0;
  try {
    Labeller l(model, p);
    FAIL() << "accepted gate_distance 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("~labelling/gate_distance"), std::string::npos)
        << e.what();
  }
  p = LabellerParams{};
  p.reach_tolerance = std::nan("");
  EXPECT_THROW(Labeller(model, p), std::invalid_argument);
}

// --- the real recording -------------------------------------------------------------------

struct Real {
  io::Recording rec;
  std::unique_ptr<HandModel> model;
  std::vector<int> column;  ///< model marker -> recording column
};

const Real* real() {
  static std::unique_ptr<Real> r = [] {
    const std::string path = hand_ik::test::realRecordingPath();
    if (path.empty()) return std::unique_ptr<Real>();
    auto out = std::make_unique<Real>();
    out->rec = io::readMocapFile(path);
    out->model = std::make_unique<HandModel>(
        HandModel::fromUrdfFile("config/urdf/hand_right_qualisys_subject.urdf",
                                loadMarkerMap("config/markers_glove.yaml")));
    for (int m = 0; m < out->model->markerCount(); ++m) {
      const auto c = out->rec.findLabel(out->model->markerLabel(m));
      out->column.push_back(c ? static_cast<int>(*c) : -1);
    }
    return out;
  }();
  return r.get();
}

/// Joint centres differ by more than `tol` between two poses (any finger, any point).
bool jointsDiffer(const HandPose& a, const HandPose& b, double tol) {
  for (int f = 0; f < kFingers; ++f)
    for (int k = 0; k < kPointsPerFinger; ++k)
      if ((a.joints[f][k] - b.joints[f][k]).norm() > tol) return true;
  return false;
}

struct StripRun {
  long hand_samples{0};  ///< visible hand-marker samples
  long correct{0};       ///< of them, given their true label
  long wrong{0};         ///< a point labelled as a marker it is not
  int frames{0};
  int equal_frames{0};  ///< joint centres within 0.1 mm of the labelled run's
  int acquisitions{0};
};

/// Strips the labels of every marker of the recording (hand and body), shuffles the points
/// per frame, adds `ghosts` uniform points in a 1 m box around the hand, labels and tracks
/// them, and tracks the labelled frames beside.
StripRun runStripped(const Real& r, int ghosts, unsigned seed) {
  const HandModel& m = *r.model;
  Tracker labelled(m, TrackerParams{});
  Tracker unlabelled(m, TrackerParams{});
  Labeller labeller(m, LabellerParams{});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> box(-0.5, 0.5);
  StripRun run;
  const int hand_index_count = m.markerCount();
  for (const io::Frame& f : r.rec.frames) {
    MarkerFrame truth;
    truth.stamp = f.time;
    for (int k = 0; k < hand_index_count; ++k) {
      const int c = r.column[static_cast<std::size_t>(k)];
      truth.visible[k] = c >= 0 && !f.markers[static_cast<std::size_t>(c)].occluded;
      truth.position[k] = truth.visible[k] ? f.markers[static_cast<std::size_t>(c)].position
                                           : Eigen::Vector3d::Zero();
    }
    // All the recording's markers (21: hand and body), then ghosts, shuffled.
    std::vector<std::pair<Eigen::Vector3d, int>> pts;  // (position, true model marker or -1)
    std::vector<std::size_t> source;                   // recording column, or its size: ghost
    for (std::size_t c = 0; c < f.markers.size(); ++c) {
      if (f.markers[c].occluded) continue;
      source.push_back(c);
      int mk = -1;
      for (int k = 0; k < hand_index_count; ++k)
        if (r.column[static_cast<std::size_t>(k)] == static_cast<int>(c)) mk = k;
      pts.emplace_back(f.markers[c].position, mk);
    }
    const Eigen::Vector3d centre = truth.position[m.palm().marker[0]];
    for (int g = 0; g < ghosts; ++g) {
      pts.emplace_back(centre + Eigen::Vector3d(box(rng), box(rng), box(rng)), -1);
      source.push_back(f.markers.size());
    }
    std::vector<std::size_t> order(pts.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    {
      auto p2 = pts;
      auto s2 = source;
      for (std::size_t i = 0; i < order.size(); ++i) {
        pts[i] = p2[order[i]];
        source[i] = s2[order[i]];
      }
    }
    PointFrame in;
    in.stamp = f.time;
    in.count = static_cast<int>(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      in.position[i] = pts[i].first;
      in.given[i] = -1;
    }
    MarkerFrame labelled_frame;
    const LabelReport& rep = labeller.label(in, labelled_frame);
    if (rep.status == LabelStatus::kAcquired) ++run.acquisitions;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const int got = rep.marker[i];
      if (pts[i].second >= 0) {
        ++run.hand_samples;
        if (got == pts[i].second) ++run.correct;
      }
      if (got >= 0 && got != pts[i].second) {
        ++run.wrong;
        if (std::getenv("HAND_IK_LABEL_TRACE") != nullptr)
          std::printf("frame %d: point of %s labelled %s\n", run.frames,
                      source[i] < r.rec.labels.size() ? r.rec.labels[source[i]].c_str() : "ghost",
                      m.markerLabel(got).c_str());
      }
    }
    const HandPose& a = labelled.update(truth);
    const HandPose& b = unlabelled.update(labelled_frame);
    labeller.observe(b);
    ++run.frames;
    if (!jointsDiffer(a, b, 1e-4)) ++run.equal_frames;
  }
  std::printf(
      "ghosts %d: %ld of %ld hand-marker samples labelled right (%.3f %%), %ld points "
      "mislabelled, joint centres within 0.1 mm of the labelled run in %d of %d frames "
      "(%.2f %%), %d acquisitions\n",
      ghosts, run.correct, run.hand_samples, 100.0 * run.correct / std::max(1L, run.hand_samples),
      run.wrong, run.equal_frames, run.frames, 100.0 * run.equal_frames / std::max(1, run.frames),
      run.acquisitions);
  return run;
}

TEST(LabellerRecording, StrippedShuffledLabelsRecovered) {
  const Real* r = real();
  if (r == nullptr) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const StripRun run = runStripped(*r, 0, 11);
  ASSERT_GT(run.hand_samples, 30000);
  EXPECT_GE(static_cast<double>(run.correct), 0.995 * static_cast<double>(run.hand_samples));
  EXPECT_GE(static_cast<double>(run.equal_frames), 0.99 * run.frames);
  EXPECT_EQ(run.acquisitions, 1);
}

TEST(LabellerRecording, FiveGhostPointsPerFrame) {
  const Real* r = real();
  if (r == nullptr) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const StripRun run = runStripped(*r, 5, 12);
  EXPECT_GE(static_cast<double>(run.correct), 0.99 * static_cast<double>(run.hand_samples));
  EXPECT_GE(static_cast<double>(run.equal_frames), 0.99 * run.frames);
}

/// The recording's visible points of frame `k` (hand and body), each with its model marker
/// (-1: not a hand marker).
std::vector<std::pair<Eigen::Vector3d, int>> recordingPoints(const Real& r, std::size_t k) {
  std::vector<std::pair<Eigen::Vector3d, int>> pts;
  const io::Frame& f = r.rec.frames[k];
  for (std::size_t c = 0; c < f.markers.size(); ++c) {
    if (f.markers[c].occluded) continue;
    int mk = -1;
    for (int m = 0; m < r.model->markerCount(); ++m)
      if (r.column[static_cast<std::size_t>(m)] == static_cast<int>(c)) mk = m;
    pts.emplace_back(f.markers[c].position, mk);
  }
  return pts;
}

void toPointFrame(const std::vector<std::pair<Eigen::Vector3d, int>>& pts, double stamp,
                  PointFrame& in) {
  in.stamp = stamp;
  in.count = static_cast<int>(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    in.position[i] = pts[i].first;
    in.given[i] = -1;
  }
}

/// Mirror image through the plane x = 0 of the recording frame.
Eigen::Vector3d mirrored(const Eigen::Vector3d& p) {
  return Eigen::Vector3d(-p.x(), p.y(), p.z());
}

TEST(LabellerRecording, AcquiresFromAnyFrame) {
  const Real* r = real();
  if (r == nullptr) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  std::mt19937 rng(5);
  int starts = 0, acquired = 0;
  long samples = 0, right = 0, wrong = 0;
  for (std::size_t k = 0; k < r->rec.frames.size(); k += 50) {
    Labeller labeller(*r->model, LabellerParams{});
    auto pts = recordingPoints(*r, k);
    std::shuffle(pts.begin(), pts.end(), rng);
    PointFrame in;
    toPointFrame(pts, r->rec.frames[k].time, in);
    MarkerFrame out;
    const LabelReport& rep = labeller.label(in, out);
    ++starts;
    if (rep.status == LabelStatus::kAcquired) ++acquired;
    if (std::getenv("HAND_IK_LABEL_TRACE") != nullptr)
      std::printf("start %zu: found %d cost %.2f\n", k, rep.acquisition_found,
                  rep.acquisition_cost);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (pts[i].second < 0) continue;
      ++samples;
      if (rep.marker[i] == pts[i].second) ++right;
      if (rep.marker[i] >= 0 && rep.marker[i] != pts[i].second) ++wrong;
      if (rep.marker[i] != pts[i].second && std::getenv("HAND_IK_LABEL_TRACE") != nullptr)
        std::printf("start %zu: %s labelled %s\n", k, r->model->markerLabel(pts[i].second).c_str(),
                    rep.marker[i] >= 0 ? r->model->markerLabel(rep.marker[i]).c_str() : "-");
    }
  }
  std::printf(
      "acquisition from %d frames: %d acquired, %ld of %ld hand-marker samples right, %ld "
      "wrong\n",
      starts, acquired, right, samples, wrong);
  EXPECT_EQ(acquired, starts);
  // The rest are left out for now (little_middle outside its reachable set in some frames:
  // the glove's middle markers slide) and found by the tracking that follows.
  EXPECT_GE(static_cast<double>(right), 0.98 * static_cast<double>(samples));
  EXPECT_EQ(wrong, 0);
}

TEST(LabellerRecording, MirrorHandIsNotAcquired) {
  // The mirror image of the right hand has the palm triangle's side lengths, but its
  // fingers lie outside the right model's reachable sets when its triangle is fitted.
  const Real* r = real();
  if (r == nullptr) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  int starts = 0, acquired = 0;
  for (std::size_t k = 0; k < r->rec.frames.size(); k += 50) {
    Labeller labeller(*r->model, LabellerParams{});
    auto pts = recordingPoints(*r, k);
    for (auto& p : pts) p.first = mirrored(p.first);
    PointFrame in;
    toPointFrame(pts, r->rec.frames[k].time, in);
    MarkerFrame out;
    ++starts;
    const LabelReport& rep = labeller.label(in, out);
    if (rep.status == LabelStatus::kAcquired) ++acquired;
    if (std::getenv("HAND_IK_LABEL_TRACE") != nullptr)
      std::printf("mirror start %zu: found %d cost %.2f\n", k, rep.acquisition_found,
                  rep.acquisition_cost);
  }
  std::printf("mirror image: acquired from %d of %d frames\n", acquired, starts);
  EXPECT_EQ(acquired, 0);
}

TEST(LabellerRecording, TwoHandsInOneCloudCrossing) {
  // The recording and its mirror image through a plane near the hand: a left and a right
  // hand in one cloud (with the body markers of both), passing within 3 cm of each other.
  // The right hand's labeller must label its own hand and leave the other out; the left
  // hand's labeller sees the mirror image of the same cloud, so this is both hands.
  const Real* r = real();
  if (r == nullptr) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const HandModel& m = *r->model;
  // The plane x = c with c chosen so that the nearest hand marker comes within 6 mm of it
  // (the hands within 12 mm).
  double max_x = -1e9;
  for (std::size_t k = 0; k < r->rec.frames.size(); ++k)
    for (const auto& p : recordingPoints(*r, k))
      if (p.second >= 0) max_x = std::max(max_x, p.first.x());
  const double c = max_x + 0.006;
  auto reflect = [c](const Eigen::Vector3d& p) {
    return Eigen::Vector3d(2.0 * c - p.x(), p.y(), p.z());
  };
  Labeller labeller(m, LabellerParams{});
  std::mt19937 rng(9);
  long samples = 0, right = 0, wrong = 0;
  int close_frames = 0;
  double closest = 1e9;
  for (std::size_t k = 0; k < r->rec.frames.size(); ++k) {
    auto pts = recordingPoints(*r, k);
    const std::size_t own = pts.size();
    double nearest = 1e9;
    for (std::size_t i = 0; i < own; ++i) {
      if (pts[i].second >= 0) {
        for (std::size_t j = 0; j < own; ++j)
          if (pts[j].second >= 0)
            nearest = std::min(nearest, (pts[i].first - reflect(pts[j].first)).norm());
      }
      pts.emplace_back(reflect(pts[i].first), -1);
    }
    closest = std::min(closest, nearest);
    if (nearest < 0.03) ++close_frames;
    std::shuffle(pts.begin(), pts.end(), rng);
    PointFrame in;
    toPointFrame(pts, r->rec.frames[k].time, in);
    MarkerFrame out;
    const LabelReport& rep = labeller.label(in, out);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (pts[i].second >= 0) {
        ++samples;
        if (rep.marker[i] == pts[i].second) ++right;
      }
      if (rep.marker[i] >= 0 && rep.marker[i] != pts[i].second) ++wrong;
    }
  }
  std::printf(
      "two hands: closest %.1f mm, %d frames within 3 cm; %ld of %ld hand samples right, %ld "
      "points of the other hand or the body taken\n",
      closest * 1e3, close_frames, right, samples, wrong);
  EXPECT_LT(closest, 0.03);
  EXPECT_GT(close_frames, 100);
  EXPECT_GE(static_cast<double>(right), 0.99 * static_cast<double>(samples));
  EXPECT_LE(static_cast<double>(wrong), 0.01 * static_cast<double>(samples));
}

TEST(LabellerRecording, LabelSwapsRepaired) {
  // Labelled input with swaps of 1-100 frames between two random hand markers: the labeller
  // assigns by geometry and reports each swapped marker as repaired.
  const Real* r = real();
  if (r == nullptr) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const HandModel& m = *r->model;
  Labeller labeller(m, LabellerParams{});
  std::mt19937 rng(21);
  std::uniform_int_distribution<int> pick(0, m.markerCount() - 1);
  std::uniform_int_distribution<int> length(1, 100);
  int swap_a = -1, swap_b = -1, swap_left = 0, pause = 5;
  long swapped = 0, repaired = 0, false_repairs = 0, swaps = 0;
  int longest_wrong = 0, run_wrong = 0;
  for (std::size_t k = 0; k < r->rec.frames.size(); ++k) {
    if (swap_left == 0 && --pause <= 0) {
      swap_a = pick(rng);
      do swap_b = pick(rng);
      while (swap_b == swap_a);
      swap_left = length(rng);
      pause = 5;
      ++swaps;
    }
    auto pts = recordingPoints(*r, k);
    PointFrame in;
    toPointFrame(pts, r->rec.frames[k].time, in);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      int g = pts[i].second;
      if (swap_left > 0 && g == swap_a)
        g = swap_b;
      else if (swap_left > 0 && g == swap_b)
        g = swap_a;
      in.given[i] = static_cast<std::int8_t>(g);
    }
    MarkerFrame out;
    const LabelReport& rep = labeller.label(in, out);
    bool any_wrong = false;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const int t = pts[i].second;
      if (t < 0) continue;
      const bool was_swapped = in.given[i] != t;
      const bool right = rep.marker[i] == t;
      any_wrong = any_wrong || (in.given[i] >= 0 && !right);
      if (was_swapped) {
        ++swapped;
        if (right && (rep.repaired & (1u << t)) != 0) ++repaired;
      } else if ((rep.repaired & (1u << t)) != 0) {
        ++false_repairs;
      }
    }
    run_wrong = any_wrong ? run_wrong + 1 : 0;
    longest_wrong = std::max(longest_wrong, run_wrong);
    if (swap_left > 0) --swap_left;
  }
  std::printf(
      "label swaps: %ld swaps, %ld of %ld swapped samples repaired, %ld false repairs, longest "
      "run of frames with a wrong label %d\n",
      swaps, repaired, swapped, false_repairs, longest_wrong);
  EXPECT_GT(swaps, 40);
  EXPECT_GE(static_cast<double>(repaired), 0.99 * static_cast<double>(swapped));
  EXPECT_LE(longest_wrong, 1);
  EXPECT_EQ(false_repairs, 0);
}

TEST(LabellerRecording, NoAllocationPerFrame) {
  const Real* r = real();
  if (r == nullptr) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const HandModel& m = *r->model;
  std::vector<PointFrame> frames(r->rec.frames.size());
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> box(-0.5, 0.5);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    auto pts = recordingPoints(*r, k);
    for (int g = 0; g < 5; ++g)
      pts.emplace_back(pts.front().first + Eigen::Vector3d(box(rng), box(rng), box(rng)), -1);
    std::shuffle(pts.begin(), pts.end(), rng);
    toPointFrame(pts, r->rec.frames[k].time, frames[k]);
  }
  Labeller labeller(m, LabellerParams{});
  Tracker tracker(m, TrackerParams{});
  MarkerFrame out;
  std::size_t count = 0;
  int acquisitions = 0;
  {
    hand_ik::test::AllocationCounter counter;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      if (k % 1000 == 0) labeller.reset();  // acquisitions too
      if (labeller.label(frames[k], out).status == LabelStatus::kAcquired) ++acquisitions;
      labeller.observe(tracker.update(out));
    }
    count = counter.count();
  }
  EXPECT_EQ(acquisitions, 3);
  EXPECT_EQ(count, 0u);
}

}  // namespace
}  // namespace hand_ik::hand
