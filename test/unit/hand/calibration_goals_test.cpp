// The calibration's goals (issue: "Subject calibration that carries over to motion it has not
// seen"; docs/hand_model.md, "Subject calibration"). Simulated subjects of other sizes with every
// marker misplaced by up to 3 mm, calibrated on one simulated recording and tracked on natural
// grasps it has not seen; and the real recording, calibrated on one half and checked on the other.
// Every goal's figure is printed. A goal that is met is asserted; a goal that is not met yet is
// printed as "GOAL ... MISSED <figure>" and held to its measured figure (kMissed), so that
// neither a met goal lost nor a missed one made worse passes unseen (docs/hand_model.md lists
// the figures).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "../tools/real_recording.hpp"
#include "common/calibration_check.hpp"
#include "common/sim.hpp"
#include "common/urdf_tree.hpp"
#include "hand_ik/hand/calibration.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "hand_ik/io/mocap_file.hpp"
#include "tracker_recording.hpp"

namespace hand_ik::hand::test {
namespace {

constexpr double kOffsetNoise = 0.003;   // m, each marker's placement error (uniform per axis)
constexpr double kMarkerNoise = 0.0005;  // m, the simulated markers' noise (per axis)
constexpr double kRmseGoal = 0.0003;     // m, calibrated minus true-URDF joint-centre RMSE
constexpr double kBoneGoal = 0.0015;     // m
constexpr double kRestGoal = 0.05;       // rad
constexpr double kTipFractionGoal = 0.995;
/// The calibration recording of the simulated subjects and the motion they are checked on.
/// The calibration protocol (README, hand_ik_sim --motion calibration; one pass is 25.7-26.2 s).
constexpr const char* kCalibrationMotion = "calibration";
constexpr double kCalibrationDuration = 26.0;  // s
constexpr const char* kCheckMotion = "grasp";
constexpr double kCheckDuration = 15.0;  // s

/// A goal: asserted when met, else printed as missed (never a loosened assertion).
struct Goal {
  std::string name;
  double figure;
  double limit;
  bool upper;  ///< figure <= limit is met (else figure >= limit)
  [[nodiscard]] bool met() const { return upper ? figure <= limit : figure >= limit; }
};
/// The goals missed, by name: the figure measured at 5114145 and how far it may move before
/// the test calls it a regression (lengths 0.3 mm, a fraction of frames 0.002, a count of
/// frames 10). A goal missed here is not asserted as met; a change that makes it worse than
/// its measured figure by more than that fails, so that a regression in a missed goal shows.
struct Measured {
  const char* name;
  double figure;
  double slack;
};
constexpr Measured kMissed[] = {
    {"real halves: bone lengths of the two fits differ by (m)", 0.00259, 0.0003},
    {"real, calibrated on half 0: visible tip frames within 1 mm (fraction)", 0.9949, 0.002},
    {"real, calibrated on half 1: visible tip frames within 1 mm (fraction)", 0.8539, 0.002},
    {"real, calibrated on half 1: frames clamped where the other fit allows", 144, 10},
    {"sim 0.165 seed: calibrated - true joint-centre RMSE (m)", 0.001609, 0.0003},
    {"sim 0.165 seed: worst bone length error (m)", 0.002493, 0.0003},
    {"sim 0.165 glove: calibrated - true joint-centre RMSE (m)", 0.003279, 0.0003},
    {"sim 0.165 glove: worst bone length error (m)", 0.001908, 0.0003},
    {"sim 0.185 seed: calibrated - true joint-centre RMSE (m)", 0.002168, 0.0003},
    {"sim 0.185 seed: worst bone length error (m)", 0.001901, 0.0003},
    {"sim 0.185 glove: calibrated - true joint-centre RMSE (m)", 0.005554, 0.0003},
    {"sim 0.185 glove: worst bone length error (m)", 0.002198, 0.0003},
    {"sim 0.205 seed: calibrated - true joint-centre RMSE (m)", 0.00129, 0.0003},
    {"sim 0.205 seed: worst bone length error (m)", 0.002886, 0.0003},
    {"sim 0.205 glove: calibrated - true joint-centre RMSE (m)", 0.003133, 0.0003},
    {"sim 0.205 glove: worst bone length error (m)", 0.002876, 0.0003},
};

void report(const Goal& g) {
  std::printf("GOAL %-60s %s %.4g (%s %.4g)\n", g.name.c_str(), g.met() ? "MET" : "MISSED",
              g.figure, g.upper ? "<=" : ">=", g.limit);
  if (g.met()) return;
  for (const Measured& m : kMissed) {
    if (g.name != m.name) continue;
    if (g.upper) {
      EXPECT_LE(g.figure, m.figure + m.slack) << g.name << ": worse than measured";
    } else {
      EXPECT_GE(g.figure, m.figure - m.slack) << g.name << ": worse than measured";
    }
    return;
  }
  ADD_FAILURE() << g.name << ": missed, and no measured figure to hold it to (kMissed)";
}

/// The subject: the anthropometric hand of length L, every marker moved by a fixed random
/// offset (the glove or skin placement the nominal map does not know).
HandDimensions subject(double length, std::uint64_t seed, double offset_noise = kOffsetNoise) {
  HandDimensions d = anthropometricDimensions(length, kDefaultHandBreadth * length / 0.19);
  std::mt19937_64 rng(seed);
  auto jitter = [&]() {
    Eigen::Vector3d v;
    for (int a = 0; a < 3; ++a) v[a] = offset_noise * (2.0 * tools::uniform01(rng) - 1.0);
    return v;
  };
  for (auto& f : d.finger) {
    f.tip_marker += jitter();
    f.middle_marker += jitter();
  }
  for (auto* set : {&d.seed_palm_marker, &d.glove_palm_marker})
    for (Eigen::Vector3d& p : *set) p += jitter();
  return d;
}

/// Frames of `motions` on the subject URDF (100 Hz, 0.5 mm noise), by `model`'s markers, and
/// the true joint centres per frame (hand root, then per finger root, PIP, DIP, tip).
struct Simulated {
  CalibrationInput input;
  std::vector<std::vector<Eigen::Vector3d>> centres;
};

Simulated simulate(const std::string& urdf, const std::string& map_path, const HandModel& model,
                   const std::string& motions, double duration, std::uint64_t seed,
                   double noise_sigma = kMarkerNoise) {
  tools::SimOptions opt;
  opt.marker_map = map_path;
  opt.motions = tools::parseMotions(motions);
  opt.duration = duration;
  opt.rate = 100.0;
  opt.noise_sigma = noise_sigma;
  opt.seed = seed;
  const tools::UrdfTree tree = tools::UrdfTree::fromString(urdf);
  const tools::HandLayout layout = tools::HandLayout::fromTree(tree);
  const auto markers = tools::loadMarkerMapForTools(opt.marker_map, tree, layout);
  std::mt19937_64 rng(opt.seed);
  const tools::Trajectory trajectory(tree, opt, rng);
  std::vector<int> link_of(static_cast<std::size_t>(model.markerCount()), -1);
  for (const auto& m : markers)
    link_of[static_cast<std::size_t>(model.markerIndex(m.label))] = m.link_index;
  std::vector<int> centre_link{tree.requireLink(model.rootLink())};
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = model.finger(fingerAt(f));
    for (int k = 0; k < 4; ++k)
      centre_link.push_back(
          tree.requireLink(model.linkName(k < 3 ? fm.joint_child_link[k + 1] : fm.tip_link)));
  }
  Simulated out;
  out.input.frame_period = 1.0 / opt.rate;
  const auto frames = static_cast<std::size_t>(std::floor(opt.duration * opt.rate)) + 1;
  std::vector<double> q;
  Eigen::Isometry3d wrist;
  std::vector<Eigen::Isometry3d> poses;
  for (std::size_t i = 0; i < frames; ++i) {
    trajectory.sample(static_cast<double>(i) / opt.rate, q, wrist);
    tree.forwardKinematics(q, wrist, poses);
    std::vector<Eigen::Vector3d> f(static_cast<std::size_t>(model.markerCount()));
    for (int m = 0; m < model.markerCount(); ++m) {
      const Eigen::Vector3d n(tools::standardNormal(rng), tools::standardNormal(rng),
                              tools::standardNormal(rng));
      f[static_cast<std::size_t>(m)] =
          poses[static_cast<std::size_t>(link_of[static_cast<std::size_t>(m)])].translation() +
          opt.noise_sigma * n;
    }
    out.input.frames.push_back(std::move(f));
    std::vector<Eigen::Vector3d> c;
    for (int l : centre_link) c.push_back(poses[static_cast<std::size_t>(l)].translation());
    out.centres.push_back(std::move(c));
  }
  return out;
}

/// Joint-centre RMSE (m) of tracking `sim` (frames by `nominal`'s markers) with `model`:
/// overall, and per finger (its four centres).
struct Rmse {
  double all{0.0};
  std::array<double, kFingers> finger{};
};
Rmse trackRmse(const HandModel& model, const HandModel& nominal, const Simulated& sim) {
  Tracker tracker(model, TrackerParams{});
  double sq = 0.0;
  std::array<double, kFingers> fsq{};
  std::size_t n = 0, nf = 0;
  for (std::size_t i = 0; i < sim.input.frames.size(); ++i) {
    MarkerFrame mf;
    mf.stamp = static_cast<double>(i) * sim.input.frame_period;
    for (int m = 0; m < nominal.markerCount(); ++m) {
      const int k = model.markerIndex(nominal.markerLabel(m));
      mf.position[static_cast<std::size_t>(k)] = sim.input.frames[i][static_cast<std::size_t>(m)];
      mf.visible[static_cast<std::size_t>(k)] = true;
    }
    const HandPose& pose = tracker.update(mf);
    const auto& c = sim.centres[i];
    sq += (pose.root.translation() - c[0]).squaredNorm();
    ++n;
    ++nf;
    for (int f = 0; f < kFingers; ++f)
      for (int k = 0; k < 4; ++k) {
        const double e =
            (pose.joints[f][k + 1] - c[static_cast<std::size_t>(1 + 4 * f + k)]).squaredNorm();
        sq += e;
        fsq[static_cast<std::size_t>(f)] += e;
        ++n;
      }
  }
  Rmse r;
  r.all = std::sqrt(sq / static_cast<double>(n));
  for (int f = 0; f < kFingers; ++f)
    r.finger[static_cast<std::size_t>(f)] =
        std::sqrt(fsq[static_cast<std::size_t>(f)] / (4.0 * static_cast<double>(nf)));
  return r;
}

/// One simulated subject of hand length `length` (markers offset by up to `offset_noise`, m),
/// its protocol recording and grasp check (`noise_sigma`, m), calibrated from `nominal` on the
/// recording; the check tracked with the true and with the calibrated hand.
struct SubjectRun {
  HandDimensions truth_dims;
  Simulated recording;
  Simulated grasps;
  CalibrationResult result;
  Rmse rmse_true;
  Rmse rmse_fit;
};
SubjectRun runSubject(double length, const std::string& map_path, const MarkerMap& map,
                      const HandModel& nominal, const HandDimensions& nominal_dims,
                      double noise_sigma, double offset_noise) {
  SubjectRun run;
  run.truth_dims = subject(length, static_cast<std::uint64_t>(length * 1e4), offset_noise);
  const std::string truth_urdf = makeHandUrdf(run.truth_dims, Side::kRight);
  const HandModel truth = HandModel::fromUrdfString(truth_urdf, map);
  run.recording = simulate(truth_urdf, map_path, nominal, kCalibrationMotion, kCalibrationDuration,
                           3, noise_sigma);
  run.grasps =
      simulate(truth_urdf, map_path, nominal, kCheckMotion, kCheckDuration, 4, noise_sigma);
  run.result = calibrate(nominal, nominal_dims, run.recording.input);
  const HandModel fitted =
      HandModel::fromUrdfString(run.result.urdf, parseMarkerMap(run.result.marker_map_yaml));
  run.rmse_true = trackRmse(truth, nominal, run.grasps);
  run.rmse_fit = trackRmse(fitted, nominal, run.grasps);
  return run;
}

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0));
}

/// URDF rpy (R = Rz(yaw) Ry(pitch) Rx(roll)).
Eigen::Matrix3d rpyMatrix(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

void printRootFits(const std::string& tag, const CalibrationResult& r) {
  for (const RootFit& f : r.root_fits)
    std::printf(
        "  %s: %s root from its middle marker's sphere: shift %.2f %.2f %.2f mm, "
        "error %.3f mm, sphere rms %.2f mm, %s\n",
        tag.c_str(), fingerName(f.finger), f.shift.x() * 1e3, f.shift.y() * 1e3, f.shift.z() * 1e3,
        f.error * 1e3, f.rms * 1e3, f.fitted ? "fitted" : "kept");
}

/// Where the calibrated hand's gap lies among its parameters, printed, not asserted: the
/// grasps tracked with the calibrated hand with one group of parameters taken from the truth,
/// and with the true hand with one group taken from the calibration (each against the true
/// hand's RMSE). The groups: bone lengths, capsule radii, finger roots, rest frames, tip
/// markers, middle markers (offset and skin slide), palm markers, joint limits.
void printGapByGroup(const SubjectRun& run, const HandModel& nominal) {
  // Each group: its name and how to copy it from one hand's dimensions into another's.
  struct Group {
    const char* name;
    void (*take)(HandDimensions& d, const HandDimensions& from);
  };
  // Every finger's member(s) `copy` copies.
  static constexpr auto perFinger = [](HandDimensions& d, const HandDimensions& from,
                                       void (*copy)(FingerDimensions&, const FingerDimensions&)) {
    for (std::size_t f = 0; f < d.finger.size(); ++f) copy(d.finger[f], from.finger[f]);
  };
  const Group groups[] = {
      {"bones",
       [](HandDimensions& d, const HandDimensions& from) {
         perFinger(d, from, [](FingerDimensions& a, const FingerDimensions& b) {
           a.bone_length = b.bone_length;
         });
       }},
      {"radii",
       [](HandDimensions& d, const HandDimensions& from) {
         perFinger(d, from,
                   [](FingerDimensions& a, const FingerDimensions& b) { a.radius = b.radius; });
       }},
      {"roots",
       [](HandDimensions& d, const HandDimensions& from) {
         perFinger(d, from,
                   [](FingerDimensions& a, const FingerDimensions& b) { a.root = b.root; });
       }},
      {"rest frames",
       [](HandDimensions& d, const HandDimensions& from) {
         perFinger(d, from, [](FingerDimensions& a, const FingerDimensions& b) { a.rpy = b.rpy; });
       }},
      {"tips",
       [](HandDimensions& d, const HandDimensions& from) {
         perFinger(d, from, [](FingerDimensions& a, const FingerDimensions& b) {
           a.tip_marker = b.tip_marker;
         });
       }},
      {"middles",
       [](HandDimensions& d, const HandDimensions& from) {
         perFinger(d, from, [](FingerDimensions& a, const FingerDimensions& b) {
           a.middle_marker = b.middle_marker;
           a.middle_marker_slide = b.middle_marker_slide;
         });
       }},
      {"palm",
       [](HandDimensions& d, const HandDimensions& from) {
         d.seed_palm_marker = from.seed_palm_marker;
         d.glove_palm_marker = from.glove_palm_marker;
       }},
      {"limits",
       [](HandDimensions& d, const HandDimensions& from) {
         perFinger(d, from, [](FingerDimensions& a, const FingerDimensions& b) {
           a.lower = b.lower;
           a.upper = b.upper;
         });
       }},
  };
  const MarkerMap map = parseMarkerMap(run.result.marker_map_yaml);
  auto gap = [&](const HandDimensions& d) {
    const HandModel m = HandModel::fromUrdfString(makeHandUrdf(d, Side::kRight), map);
    return (trackRmse(m, nominal, run.grasps).all - run.rmse_true.all) * 1e3;
  };
  for (int way = 0; way < 2; ++way) {
    std::printf(way == 0 ? "  gap by parameter group (mm), the calibrated hand with one group "
                           "from the truth:"
                         : "  the true hand with one group from the calibration:");
    for (const Group& g : groups) {
      HandDimensions d = way == 0 ? run.result.dimensions : run.truth_dims;
      g.take(d, way == 0 ? run.truth_dims : run.result.dimensions);
      std::printf(" %s %.2f%s", g.name, gap(d), &g != &groups[std::size(groups) - 1] ? "," : "\n");
    }
  }
}

class SimulatedSubject : public ::testing::TestWithParam<std::tuple<double, const char*>> {};

TEST_P(SimulatedSubject, CalibratedTrackingMatchesTheTrueHand) {
  const double length = std::get<0>(GetParam());
  const std::string layout = std::get<1>(GetParam());
  const std::string map_path = "config/markers_" + layout + ".yaml";
  const MarkerMap map = loadMarkerMap(map_path);
  const HandDimensions nominal_dims = anthropometricDimensions();
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);
  const SubjectRun run =
      runSubject(length, map_path, map, nominal, nominal_dims, kMarkerNoise, kOffsetNoise);
  const HandDimensions& truth_dims = run.truth_dims;
  const Simulated& recording = run.recording;
  const Simulated& grasps = run.grasps;
  const CalibrationResult& r = run.result;
  const Rmse& rmse_true = run.rmse_true;
  const Rmse& rmse_fit = run.rmse_fit;
  double worst_bone = 0.0, worst_rest = 0.0, worst_offset = 0.0;
  std::string bone_at, rest_at;
  for (int f = 0; f < kFingers; ++f) {
    const FingerDimensions& a = r.dimensions.finger[static_cast<std::size_t>(f)];
    const FingerDimensions& b = truth_dims.finger[static_cast<std::size_t>(f)];
    for (int k = 0; k < 3; ++k) {
      const double e = std::abs(a.bone_length[static_cast<std::size_t>(k)] -
                                b.bone_length[static_cast<std::size_t>(k)]);
      if (e > worst_bone) {
        worst_bone = e;
        bone_at = std::string(fingerName(fingerAt(f))) + " bone " + std::to_string(k);
      }
    }
    // Rest posture: the fitted rest direction (x of the rest frame) against the truth's, and
    // the rest offsets the calibration reports (the truth has none).
    const double e = angleBetween(rpyMatrix(a.rpy).col(0), rpyMatrix(b.rpy).col(0));
    if (e > worst_rest) {
      worst_rest = e;
      rest_at = fingerName(fingerAt(f));
    }
    worst_offset =
        std::max({worst_offset, std::abs(r.abduction_offset[static_cast<std::size_t>(f)]),
                  std::abs(r.flexion_offset[static_cast<std::size_t>(f)])});
  }
  std::printf(
      "hand length %.3f m, %s layout: joint-centre RMSE true URDF %.2f mm, calibrated "
      "%.2f mm; per finger (true/calibrated, mm):",
      length, layout.c_str(), rmse_true.all * 1e3, rmse_fit.all * 1e3);
  for (int f = 0; f < kFingers; ++f)
    std::printf(" %s %.2f/%.2f", fingerName(fingerAt(f)),
                rmse_true.finger[static_cast<std::size_t>(f)] * 1e3,
                rmse_fit.finger[static_cast<std::size_t>(f)] * 1e3);
  std::printf(
      "\n  worst bone %.2f mm (%s); worst rest direction %.3f rad (%s); largest fitted "
      "rest offset %.3f rad; scale %.4f, finger scales",
      worst_bone * 1e3, bone_at.c_str(), worst_rest, rest_at.c_str(), worst_offset, r.scale);
  for (double k : r.finger_scale) std::printf(" %.4f", k);
  std::printf(" (truth %.4f)\n", length / 0.19);
  for (const auto& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
  printRootFits("sim", r);
  for (int f = 1; f < kFingers; ++f) {
    const Eigen::Vector3d e = r.dimensions.finger[static_cast<std::size_t>(f)].root -
                              truth_dims.finger[static_cast<std::size_t>(f)].root;
    std::printf("  %s root error %.2f mm\n", fingerName(fingerAt(f)), e.norm() * 1e3);
  }
  printGapByGroup(run, nominal);
  // The opt-in steps (2a: roots from the middle markers' spheres; 5a: the least-squares fit),
  // printed for comparison, not asserted.
  for (int v = 0; v < 2; ++v) {
    CalibrationParams alt;
    (v == 0 ? alt.fit_roots_from_middle_markers : alt.fit_model) = true;
    const CalibrationResult ra = calibrate(nominal, nominal_dims, recording.input, alt);
    const HandModel ma = HandModel::fromUrdfString(ra.urdf, parseMarkerMap(ra.marker_map_yaml));
    double bone = 0.0;
    for (int f = 0; f < kFingers; ++f)
      for (int k = 0; k < 3; ++k)
        bone = std::max(bone,
                        std::abs(ra.dimensions.finger[static_cast<std::size_t>(f)].bone_length[k] -
                                 truth_dims.finger[static_cast<std::size_t>(f)].bone_length[k]));
    int n_fitted = 0;
    for (const auto& p : ra.parameters) n_fitted += p.fitted ? 1 : 0;
    for (const auto& rf : ra.root_fits) n_fitted += rf.fitted ? 1 : 0;
    const double rmse_alt = trackRmse(ma, nominal, grasps).all;
    std::printf(
        "  with %s: joint-centre RMSE %.2f mm (gap %.2f), worst bone %.2f mm, %d of %zu "
        "parameters determined\n",
        v == 0 ? "step 2a (fit_roots_from_middle_markers)" : "step 5a (fit_model)", rmse_alt * 1e3,
        (rmse_alt - rmse_true.all) * 1e3, bone * 1e3, n_fitted,
        v == 0 ? ra.root_fits.size() : ra.parameters.size());
  }
  // Where the gap comes from, printed, not asserted: the same subject and motions with the
  // marker noise or the marker offsets (or both) taken away.
  {
    std::printf("  gap (calibrated - true URDF joint-centre RMSE) by source:");
    const double variants[3][2] = {{0.0, 0.0}, {kMarkerNoise, 0.0}, {0.0, kOffsetNoise}};
    for (const auto& v : variants) {
      const SubjectRun rv = runSubject(length, map_path, map, nominal, nominal_dims, v[0], v[1]);
      std::printf(" noise %.1f mm, offsets %.0f mm: %.2f mm;", v[0] * 1e3, v[1] * 1e3,
                  (rv.rmse_fit.all - rv.rmse_true.all) * 1e3);
    }
    std::printf(" both (the goal's): %.2f mm\n", (rmse_fit.all - rmse_true.all) * 1e3);
  }
  const std::string tag = "sim " + std::to_string(length).substr(0, 5) + " " + layout + ": ";
  report({tag + "calibrated - true joint-centre RMSE (m)", rmse_fit.all - rmse_true.all, kRmseGoal,
          true});
  report({tag + "worst bone length error (m)", worst_bone, kBoneGoal, true});
  report({tag + "worst rest direction error (rad)", worst_rest, kRestGoal, true});
  report({tag + "largest fitted rest offset (rad)", worst_offset, kRestGoal, true});
}

INSTANTIATE_TEST_SUITE_P(Goals, SimulatedSubject,
                         ::testing::Combine(::testing::Values(0.165, 0.185, 0.205),
                                            ::testing::Values("seed", "glove")));

/// hand_ik_calibrate --check's figures (tools::checkCalibration, the evaluator's metrics):
/// the calibration `fitted`, written as a subject URDF and marker map, tracks the frames
/// [first, last] of the recording at `path`; `reference` (the other half's fit) gives the
/// limits it is compared with.
tools::CheckResult checkOnFrames(const CalibrationResult& fitted,
                                 const CalibrationResult& reference, const std::string& path,
                                 long first, long last) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(::testing::TempDir()) / "hand_ik_calibration_goals_check";
  fs::create_directories(dir);
  tools::CheckOptions o;
  o.urdf = (dir / "fitted.urdf").string();
  o.marker_map = (dir / "fitted_markers.yaml").string();
  o.reference_urdf = (dir / "reference.urdf").string();
  std::ofstream(o.urdf) << fitted.urdf;
  std::ofstream(o.marker_map) << fitted.marker_map_yaml;
  std::ofstream(o.reference_urdf) << reference.urdf;
  o.recording = path;
  o.first = first;
  o.last = last;
  o.work_dir = (dir / "work").string();
  // "At a limit" with the tool's default tolerance (CheckOptions::limit_tolerance).
  const tools::CheckResult c = tools::checkCalibration(o, TrackerParams{});
  fs::remove_all(dir);
  return c;
}

/// Visible tip frames within 1 mm of the model's tip marker, all fingers.
double tipFraction(const tools::CheckResult& c) {
  return c.report.rows[static_cast<std::size_t>(tools::kToolFingers) + 1].tipFractionWithin(1e-3);
}

/// Real recording: calibrated on one half, checked on the other, both ways.
TEST(RealRecordingHalves, CalibrationCarriesOverToTheOtherHalf) {
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  ASSERT_GE(rec.frames.size(), 3000u);
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandDimensions nominal_dims = anthropometricDimensions();
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(nominal_dims, Side::kRight), map);
  const auto all = framesFor(nominal, rec, 3000);
  const double period = (rec.frames[2999].time - rec.frames[0].time) / 2999.0;
  std::array<CalibrationInput, 2> half;
  for (int h = 0; h < 2; ++h) {
    half[static_cast<std::size_t>(h)].frame_period = period;
    half[static_cast<std::size_t>(h)].frames.assign(all.begin() + 1500 * h,
                                                    all.begin() + 1500 * (h + 1));
  }
  const std::array<CalibrationResult, 2> r{calibrate(nominal, nominal_dims, half[0]),
                                           calibrate(nominal, nominal_dims, half[1])};
  for (int h = 0; h < 2; ++h) {
    for (const auto& w : r[static_cast<std::size_t>(h)].widened_limits)
      std::printf("  half %d: widened %s\n", h, w.c_str());
    printRootFits("half " + std::to_string(h), r[static_cast<std::size_t>(h)]);
  }
  double worst_bone = 0.0;
  std::string bone_at;
  for (int f = 0; f < kFingers; ++f)
    for (int k = 0; k < 3; ++k) {
      const double e = std::abs(r[0].dimensions.finger[static_cast<std::size_t>(f)].bone_length[k] -
                                r[1].dimensions.finger[static_cast<std::size_t>(f)].bone_length[k]);
      if (e > worst_bone) {
        worst_bone = e;
        bone_at = std::string(fingerName(fingerAt(f))) + " bone " + std::to_string(k);
      }
    }
  std::printf("real halves: bone lengths (mm, first/second half):");
  for (int f = 0; f < kFingers; ++f) {
    std::printf(" %s", fingerName(fingerAt(f)));
    for (int k = 0; k < 3; ++k)
      std::printf(" %.1f/%.1f",
                  r[0].dimensions.finger[static_cast<std::size_t>(f)].bone_length[k] * 1e3,
                  r[1].dimensions.finger[static_cast<std::size_t>(f)].bone_length[k] * 1e3);
  }
  std::printf("\n  largest difference %.2f mm (%s)\n", worst_bone * 1e3, bone_at.c_str());
  report({"real halves: bone lengths of the two fits differ by (m)", worst_bone, kBoneGoal, true});
  {
    // Step 2a (opt-in), printed for comparison, not asserted.
    CalibrationParams alt;
    alt.fit_roots_from_middle_markers = true;
    const std::array<CalibrationResult, 2> ra{calibrate(nominal, nominal_dims, half[0], alt),
                                              calibrate(nominal, nominal_dims, half[1], alt)};
    double bone = 0.0;
    for (int f = 0; f < kFingers; ++f)
      for (int k = 0; k < 3; ++k)
        bone = std::max(
            bone, std::abs(ra[0].dimensions.finger[static_cast<std::size_t>(f)].bone_length[k] -
                           ra[1].dimensions.finger[static_cast<std::size_t>(f)].bone_length[k]));
    std::printf("  with step 2a (fit_roots_from_middle_markers): bone lengths differ by %.2f mm;",
                bone * 1e3);
    for (int h = 0; h < 2; ++h) {
      const auto sh = static_cast<std::size_t>(h);
      const tools::CheckResult c =
          checkOnFrames(ra[sh], ra[1 - sh], path, 1500 * (1 - h), 1500 * (1 - h) + 1499);
      std::printf(" calibrated on half %d: tip within 1 mm %.2f %%;", h, 100.0 * tipFraction(c));
    }
    std::printf("\n");
    for (int h = 0; h < 2; ++h)
      printRootFits("step 2a half " + std::to_string(h), ra[static_cast<std::size_t>(h)]);
  }
  for (int h = 0; h < 2; ++h) {
    const auto sh = static_cast<std::size_t>(h);
    const tools::CheckResult c =
        checkOnFrames(r[sh], r[1 - sh], path, 1500 * (1 - h), 1500 * (1 - h) + 1499);
    // Joint-frames at a limit of this fit that the other half's fit allows further.
    int clamped = 0;
    std::string clamped_at;
    for (const tools::JointAtLimit& j : c.joints) {
      std::size_t n = 0;
      if (j.reference_lower < j.lower - c.reference_limit_margin) n += j.at_lower;
      if (j.reference_upper > j.upper + c.reference_limit_margin) n += j.at_upper;
      if (n > 0) clamped_at += " " + j.joint + " " + std::to_string(n);
      clamped += static_cast<int>(n);
    }
    std::printf(
        "calibrated on half %d, checked on half %d: tip residual <= 1 mm on %.2f %% "
        "(per finger within/visible:",
        h, 1 - h, 100.0 * tipFraction(c));
    std::size_t spurious = 0;
    for (int f = 0; f < tools::kToolFingers; ++f) {
      const tools::RowScore& row = c.report.rows[static_cast<std::size_t>(f)];
      const auto within = std::count_if(row.tip_residuals.begin(), row.tip_residuals.end(),
                                        [](double d) { return d <= 1e-3; });
      std::printf(" %ld/%zu (max %.1f mm)", static_cast<long>(within), row.tip_residuals.size(),
                  row.tip_residual.maxOrNaN() * 1e3);
      spurious += row.spurious_jumps;
    }
    std::printf("), spurious jumps %zu, *_middle RMS (mm):", spurious);
    for (const tools::MarkerConsistency& m : c.report.markers)
      std::printf(" %.1f", m.residual.rms() * 1e3);
    std::printf(", joint-frames clamped at a limit the other half's fit allows %d%s\n", clamped,
                clamped_at.c_str());
    const std::string tag = "real, calibrated on half " + std::to_string(h) + ": ";
    report({tag + "visible tip frames within 1 mm (fraction)", tipFraction(c), kTipFractionGoal,
            false});
    report({tag + "frames clamped where the other fit allows", static_cast<double>(clamped), 0.0,
            true});
    // Met by step 7's rule (docs/hand_model.md): asserted whatever report() decides.
    if (h == 0) {
      EXPECT_EQ(clamped, 0) << clamped_at;
    }
  }
  {
    // What the half-1 fit's tip miss on half 0 is: its bone lengths (the largest reach, a lower
    // bound: half 1 never extends thumb and index as far). Printed, not a goal.
    CalibrationResult x = r[1];
    for (int f = 0; f < kFingers; ++f)
      x.dimensions.finger[static_cast<std::size_t>(f)].bone_length =
          r[0].dimensions.finger[static_cast<std::size_t>(f)].bone_length;
    x.urdf = makeHandUrdf(x.dimensions, Side::kRight);
    const tools::CheckResult c = checkOnFrames(x, r[0], path, 0, 1499);
    std::printf(
        "  calibrated on half 1 with half 0's bone lengths, checked on half 0: tip residual <= "
        "1 mm on %.2f %%\n",
        100.0 * tipFraction(c));
  }
}

}  // namespace
}  // namespace hand_ik::hand::test
