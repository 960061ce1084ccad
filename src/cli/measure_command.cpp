// verge measure [SCENE] [--distances A:B:STEP] [--misalignments A:B:STEP] [--trials N]
//               [--seed S] [--out DIR] [--json] [--rendered-distances LIST] [--full]
// Measures single junctions of the scene's CAD model by each method, on the simulated head:
//   verging-model   closed loop (paper III) with M from the head model, calibrated head
//   verging-probe   closed loop with M from probing moves
//   verging-iib     closed loop, head calibrated by section II.B alone (no mount step)
//   verging-stale   closed loop with the head calibration made BEFORE the misalignment
//   formula1        photogrammetry, formula (1): calibrated intrinsics, cameras assumed
//                   parallel at the vergence setting calibrated before the misalignment
//   triangulation   stereoCalibrate (at the measuring setting) + triangulatePoints
// Two sweeps: over distances (scene as given) and over an extra yaw misalignment of the
// left camera at a fixed distance (the paper's Fig. 8). Synthetic observer (no images, the
// ideal detector with the scene's centring noise) for the sweeps; the rendered observer
// (images + junction tracker) at a few distances, end to end.
// stdout: the table (or JSON); stderr: progress; DIR: measure.csv, plots (PNG).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "cli_util.hpp"
#include "commands.hpp"
#include "plot.hpp"
#include "verge/cad/model.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"
#include "verge/evaluation/scene_and_model.hpp"
#include "verge/evaluation/user_calibration.hpp"
#include "verge/simulation/simulation_rig.hpp"

namespace verge::cli {

namespace {

using namespace verge::measurement;
using namespace verge::simulation;

std::vector<double> ParseRange(const std::string& text, const std::string& what) {
  std::vector<double> out;
  if (text.find(':') != std::string::npos) {
    std::string t = text;
    for (char& c : t) {
      if (c == ':') c = ' ';
    }
    std::istringstream in(t);
    double a, b, s;
    VERGE_THROW_IF(!(in >> a >> b >> s) || !std::isfinite(a) || !std::isfinite(b) || !(s > 0) ||
                       b < a || (b - a) / s > 1000,
                   what << ": expected START:STOP:STEP with STEP > 0, got '" << text << "'");
    for (double v = a; v <= b + 1e-9 * s; v += s) out.push_back(std::abs(v) < 1e-12 ? 0.0 : v);
  } else {
    std::string t = text;
    for (char& c : t) {
      if (c == ',') c = ' ';
    }
    std::istringstream in(t);
    double v;
    while (in >> v) {
      VERGE_THROW_IF(!std::isfinite(v), what << ": '" << text << "' has a non-finite number");
      out.push_back(v);
    }
    VERGE_THROW_IF(!in.eof(), what << ": cannot read '" << text << "' as numbers");
  }
  VERGE_THROW_IF(out.empty(), what << ": no values in '" << text << "'");
  return out;
}

struct Placement {
  int junction_id = -1;
  Vec3 p_in_world = Vec3::Zero();
  Pose3 world_T_robot = Pose3::Identity();
};

// A robot pose inside the model's bounding box from which the head sees junction j at
// range ~Z from both cameras, fixatable within the joint limits.
// A CSV field's text with its double quotes doubled (RFC 4180).
std::string CsvQuoted(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '"') out += '"';
    out += c == '\n' ? ' ' : c;
  }
  return out;
}

// A junction the tracker can find, by the localiser's selection rules (selection.hpp): two
// visible branches of 20 px or more in clearly different directions, and no other visible
// junction within 12 px (twin corners converge on the wrong one).
bool Detectable(const cad::ViewResult& view, int junction_id) {
  const cad::VisibleJunction* me = nullptr;
  for (const auto& vj : view.junctions) {
    if (vj.junction_id == junction_id) me = &vj;
  }
  if (me == nullptr) return false;
  for (const auto& vj : view.junctions) {
    if (vj.junction_id != junction_id && (vj.pixel - me->pixel).norm() < 12.0) return false;
  }
  for (size_t a = 0; a < me->branch_lengths_px.size(); ++a) {
    for (size_t b = a + 1; b < me->branch_lengths_px.size(); ++b) {
      if (me->branch_lengths_px[a] < 20.0 || me->branch_lengths_px[b] < 20.0) continue;
      const double c = me->branch_directions_px[a].dot(me->branch_directions_px[b]);
      if (std::abs(c) < std::cos(DegToRad(20))) return true;
    }
  }
  return false;
}

bool FindPlacement(const cad::Model& model, const Scene& scene, double range, Rng& rng,
                   Placement* out) {
  const auto& junctions = model.junctions();
  if (junctions.empty()) return false;
  const Vec3 lo = model.bbox_min(), hi = model.bbox_max();
  const Pose3 robot_T_head = scene.truth.robot_T_head;
  const double head_z = (scene.world_T_robot * robot_T_head).translation().z() +
                        scene.truth.geometry.tilt_axis_height_m + scene.truth.geometry.camera_up_m;
  const HeadKinematics truth(scene.truth.geometry);
  for (int attempt = 0; attempt < 600; ++attempt) {
    const cad::Junction& j =
        junctions[static_cast<size_t>(Uniform(rng, 0, static_cast<double>(junctions.size())))];
    const double dz = j.position.z() - head_z;
    if (std::abs(dz) > 0.6 * range) continue;
    const double h = std::sqrt(range * range - dz * dz);
    const double theta = Uniform(rng, -kPi, kPi);
    const Vec3 head_xy = j.position - h * Vec3(std::cos(theta), std::sin(theta), 0);
    const double yaw = theta + DegToRad(Uniform(rng, -15, 15));
    const Mat3 R = RotationFromRpy(0, 0, yaw);
    Vec3 robot_xy = head_xy - R * robot_T_head.translation();
    if (robot_xy.x() < lo.x() + 0.3 || robot_xy.x() > hi.x() - 0.3 || robot_xy.y() < lo.y() + 0.3 ||
        robot_xy.y() > hi.y() - 0.3) {
      continue;
    }
    Pose3 world_T_robot = Pose3::Identity();
    world_T_robot.linear() = R;
    world_T_robot.translation() =
        Vec3(robot_xy.x(), robot_xy.y(), scene.world_T_robot.translation().z());
    const Pose3 world_T_head = world_T_robot * robot_T_head;
    const Vec3 p = world_T_head.inverse() * j.position;
    const auto q = truth.InverseFixate(p);
    if (!q) continue;
    const JointVector enc = truth.EncoderFromTrue(*q);
    if ((enc.array() < scene.spec.min_rad.array() + 0.05).any() ||
        (enc.array() > scene.spec.max_rad.array() - 0.05).any()) {
      continue;
    }
    bool seen = true;
    for (Side s : {Side::kLeft, Side::kRight}) {
      const CameraIntrinsics& cam = s == Side::kLeft ? scene.truth.left : scene.truth.right;
      const cad::ViewResult v = model.View(cam, world_T_head * truth.HeadTCamera(*q, s));
      seen &= Detectable(v, j.id);
    }
    if (!seen) continue;
    out->junction_id = j.id;
    out->p_in_world = j.position;
    out->world_T_robot = world_T_robot;
    return true;
  }
  return false;
}

struct Row {
  std::string sweep, observer, method;
  double distance_m = 0, range_m = 0, misalignment_deg = 0;
  int trial = 0;
  std::string status;
  std::string message;  // why, when not ok
  bool ok = false;
  int iterations = 0, frames = 0;
  double head_time_s = 0;
  double err3d_m = NAN, range_err_m = NAN, sigma_m = NAN, limit_m = NAN;
};

struct Calibrated {
  HeadCalibration head;          // intrinsics + head calibration (section II.B + mounts)
  HeadCalibration ii_b;          // intrinsics + section II.B alone (no mount step)
  CameraCalibrationSet stereo;   // at the parallel setting of `head`
  Vec2 parallel = Vec2::Zero();  // vergence encoders believed parallel
  bool ok = false;
  std::string message;
};

Calibrated CalibrateAll(SimulationRig& rig, const Scene& scene, std::uint64_t seed) {
  Calibrated c;
  // The `verge calibrate` preset of the user's calibration: the stereo baseline and the
  // camera mounts (evaluation/user_calibration.hpp).
  evaluation::UserCalibrationOptions uo;
  uo.camera_seed = DeriveSeed(seed, 1);
  uo.stereo_baseline = true;
  uo.calibrate_mounts = true;
  uo.mounts.seed = DeriveSeed(seed, 4);
  const evaluation::UserCalibration cal = evaluation::CalibrateAsUser(rig, scene, uo);
  if (!cal.cameras.ok) {
    c.message = "camera calibration: " + cal.cameras.message;
    return c;
  }
  const HeadCalibrationSummary& h = cal.head;
  const HeadCalibration& believed = cal.intrinsics;
  if (!h.ok) {
    c.message = h.BriefReport();
    return c;
  }
  c.head = h.calibrated;
  c.ii_b = h.calibrated;
  c.ii_b.geometry = believed.geometry;
  c.ii_b.geometry.joint_zero = h.hard_stops.joint_zero;
  c.ii_b.geometry.joint_zero[kVergeLeft] = h.vergence.zero_left_rad;
  c.ii_b.geometry.joint_zero[kVergeRight] = h.vergence.zero_right_rad;
  c.ii_b.geometry.left_mount_ypr.x() = c.ii_b.geometry.right_mount_ypr.x() = 0.0;
  c.parallel =
      Vec2(c.head.geometry.joint_zero[kVergeLeft], c.head.geometry.joint_zero[kVergeRight]);
  c.stereo = rig.CalibrateCameras(c.head, c.parallel, DeriveSeed(seed, 2));
  if (!c.stereo.ok) {
    c.message = "stereo calibration: " + c.stereo.message;
    return c;
  }
  c.ok = true;
  return c;
}

double RangeOf(const HeadCalibration& c, const Vec3& p) {
  return (p - Vec3(0, 0, c.geometry.tilt_axis_height_m + c.geometry.camera_up_m)).norm();
}

// Runs every method on one placement; appends rows.
void MeasureOne(SimulationRig& rig, const Scene& scene, const Calibrated& current,
                const Calibrated& stale, const Placement& place, const std::string& sweep,
                double distance, double misalignment_deg, int trial, bool with_stale,
                std::uint64_t seed, std::vector<Row>* rows) {
  rig.SetRobotPose(place.world_T_robot);
  const Pose3 world_T_head = rig.WorldTHeadTrue();
  const Vec3 p_true = world_T_head.inverse() * place.p_in_world;
  // The robot's pose guess: 1 cm and 0.3 deg off (the loop must find the junction anyway).
  Rng rng(DeriveSeed(seed, 3));
  const Pose3 guess =
      world_T_head *
      PoseFromXyzRpy(
          0.01 * Vec3(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng)),
          DegToRad(0.3) * Vec3(StandardNormal(rng), StandardNormal(rng), StandardNormal(rng)));
  const Vec3 p_pred = guess.inverse() * place.p_in_world;
  const double range = RangeOf(scene.truth, p_true);
  const double limit =
      DepthSigmaLimit(range, scene.truth.geometry.baseline_m, scene.spec.resolution_rad[2],
                      scene.centring_noise_px, scene.nominal.left.fx);
  auto base_row = [&](const std::string& method) {
    Row r;
    r.sweep = sweep;
    r.observer = ObserverName(rig.observer());
    r.method = method;
    r.distance_m = distance;
    r.range_m = range;
    r.misalignment_deg = misalignment_deg;
    r.trial = trial;
    r.limit_m = limit;
    return r;
  };
  auto finish_point = [&](Row& r, const Vec3& p, const Mat3& cov) {
    r.ok = AllFinite(p);
    if (!r.ok) return;
    r.err3d_m = (p - p_true).norm();
    r.range_err_m = RangeOf(scene.truth, p) - range;
    const Vec3 dir =
        (p_true -
         Vec3(0, 0, scene.truth.geometry.tilt_axis_height_m + scene.truth.geometry.camera_up_m))
            .normalized();
    r.sigma_m = std::sqrt(std::max(0.0, dir.dot(cov * dir)));
  };
  // Verging.
  struct V {
    const char* name;
    TableSource table;
    const HeadCalibration* head;
  };
  std::vector<V> vergings = {{"verging-model", TableSource::kModel, &current.head},
                             {"verging-probe", TableSource::kProbe, &current.head},
                             {"verging-iib", TableSource::kModel, &current.ii_b}};
  if (with_stale) vergings.push_back({"verging-stale", TableSource::kModel, &stale.head});
  int k = 0;
  for (const V& v : vergings) {
    Row r = base_row(v.name);
    auto det = rig.MakeJunctionDetector(place.junction_id, place.p_in_world, guess, *v.head,
                                        DeriveSeed(seed, 10 + k++));
    VergeOptions o;
    o.table = v.table;
    o.junction_id = place.junction_id;
    o.centring_sigma_px = scene.centring_noise_px;
    // Section II.B alone does not model the mount pitch: the rows of the two cameras
    // disagree by the pitch difference (~0.9 deg on the bundled scene) and the loop's stereo
    // gate calls every fixation STEREO_MISMATCH. The comparison is about the range: gate off.
    if (v.head == &current.ii_b) o.max_consistency_chi2 = std::numeric_limits<double>::infinity();
    const VergeSummary s = Verge(rig.head(), *det, *v.head, p_pred, o);
    r.status = VergeStatusName(s.status);
    if (!s.usable()) r.message = s.message;
    r.iterations = s.iterations;
    r.frames = s.frames;
    r.head_time_s = s.head_time_s;
    if (s.usable()) finish_point(r, s.p_in_head, s.covariance);
    rows->push_back(r);
  }
  // Photogrammetry: formula (1) with the stale calibration, triangulation with the current.
  for (int m = 0; m < 2; ++m) {
    const bool formula = m == 0;
    const Calibrated& cal = formula ? stale : current;
    Row r = base_row(formula ? "formula1" : "triangulation");
    auto det = rig.MakeJunctionDetector(place.junction_id, place.p_in_world, guess, cal.head,
                                        DeriveSeed(seed, 20 + m));
    const double t0 = rig.head().HeadTime();
    Vec2 pl, pr;
    JointVector enc;
    std::string message;
    if (!rig.ShootParallel(*det, cal.head, p_pred, cal.parallel, &pl, &pr, &enc, &message)) {
      r.status = "JUNCTION_NOT_FOUND";
      r.message = message;
      r.head_time_s = rig.head().HeadTime() - t0;
      rows->push_back(r);
      continue;
    }
    r.status = "MEASURED";
    r.frames = 1;
    r.head_time_s = rig.head().HeadTime() - t0;
    const HeadKinematics kin(cal.head.geometry);
    JointVector q = kin.TrueFromEncoder(enc);
    if (formula) {
      q[kVergeLeft] = q[kVergeRight] = 0.0;  // assumed parallel
      const PointObservation o =
          ParallelStereoPoint(pl, pr, cal.head.left, cal.head.right, cal.head.geometry.baseline_m,
                              kin.HeadTCamera(q, Side::kLeft), scene.centring_noise_px);
      finish_point(r, o.p_in_head, o.covariance);
    } else {
      const PointObservation o = TriangulateStereoPoint(
          pl, pr, cal.stereo.stereo, kin.HeadTCamera(q, Side::kLeft), scene.centring_noise_px);
      finish_point(r, o.p_in_head, o.covariance);
    }
    rows->push_back(r);
  }
}

struct Stat {
  int n = 0, ok = 0;
  double sum_abs = 0, sum_sq = 0, sum = 0, sum_3d = 0, sum_pct = 0, sum_it = 0, sum_t = 0,
         sum_limit = 0, sum_range = 0;
  void Add(const Row& r) {
    ++n;
    if (!r.ok) return;
    ++ok;
    sum += r.range_err_m;
    sum_abs += std::abs(r.range_err_m);
    sum_sq += r.range_err_m * r.range_err_m;
    sum_3d += r.err3d_m;
    sum_pct += 100.0 * r.err3d_m / r.range_m;
    sum_it += r.iterations;
    sum_t += r.head_time_s;
    sum_limit += r.limit_m;
    sum_range += r.range_m;
  }
  double Rms() const { return ok ? std::sqrt(sum_sq / ok) : NAN; }
  double Mean() const { return ok ? sum / ok : NAN; }
  double Std() const {
    return ok > 1 ? std::sqrt(std::max(0.0, (sum_sq - sum * sum / ok) / (ok - 1))) : NAN;
  }
  double Mean3d() const { return ok ? sum_3d / ok : NAN; }
  double Pct() const { return ok ? sum_pct / ok : NAN; }
  double Limit() const { return ok ? sum_limit / ok : NAN; }
};

const std::vector<std::string> kMethods = {"verging-model", "verging-probe", "verging-iib",
                                           "verging-stale", "formula1",      "triangulation"};

struct MeasureArgs {
  std::string scene;
  std::string distances = "0.7:4:0.3";
  std::string misalignments = "-1.5:1.5:0.5";
  std::string rendered_distances = "1,2,3";
  double misalignment_distance = 2.0;
  int trials = 4;
  int rendered_trials = 1;
  std::uint64_t seed = 1;
  std::string out;
  bool json = false;
  bool quiet = false;
  bool full = false;
};

// The sweeps' values, parsed and checked (--full widens them).
struct MeasurePlan {
  std::vector<double> distances, misalignments, rendered;
};

using StatMap = std::map<std::tuple<std::string, std::string, std::string, double>, Stat>;

void AddMeasureOptions(CLI::App& sub, MeasureArgs* args) {
  sub.add_option("scene", args->scene, "Scene file (JSON); default: the bundled mockup scene");
  sub.add_option("--distances", args->distances,
                 "Distances (m) of the synthetic distance sweep: START:STOP:STEP or a list");
  sub.add_option(
      "--misalignments", args->misalignments,
      "Extra left-camera yaw (deg) of the misalignment sweep: START:STOP:STEP or a list");
  sub.add_option("--misalignment-distance", args->misalignment_distance,
                 "Distance (m) of the misalignment sweep")
      ->check(CLI::Range(0.5, 10.0));
  sub.add_option("--rendered-distances", args->rendered_distances,
                 "Distances (m) measured end to end on rendered images ('' or 'none': skip)");
  sub.add_option("--trials", args->trials, "Junctions per distance / misalignment (synthetic)")
      ->check(CLI::Range(1, 10000));
  sub.add_option("--rendered-trials", args->rendered_trials, "Junctions per rendered distance")
      ->check(CLI::Range(0, 1000));
  sub.add_option("--seed", args->seed, "Seed of the placements and noise");
  sub.add_option("--out", args->out, "Folder for measure.csv and the plots");
  AddJsonFlag(sub, &args->json, "the table");
  AddQuietFlag(sub, &args->quiet);
  sub.add_flag("--full", args->full,
               "Full run: 25 synthetic trials, rendered distances 0.7:4:0.3 with 3 trials");
}

MeasurePlan ParsePlan(MeasureArgs* args) {
  if (args->full) {
    args->trials = std::max(args->trials, 25);
    args->rendered_distances = "0.7:4:0.3";
    args->rendered_trials = std::max(args->rendered_trials, 3);
  }
  MeasurePlan plan;
  plan.distances = ParseRange(args->distances, "--distances");
  plan.misalignments = ParseRange(args->misalignments, "--misalignments");
  std::vector<double>& rendered = plan.rendered;
  if (!args->rendered_distances.empty() && args->rendered_distances != "none") {
    rendered = ParseRange(args->rendered_distances, "--rendered-distances");
  }
  for (double d : plan.distances)
    VERGE_THROW_IF(d < 0.45, "--distances: " << d << " m is too close");
  for (double d : rendered)
    VERGE_THROW_IF(d < 0.45, "--rendered-distances: " << d << " m is too close");
  for (double m : plan.misalignments) {
    VERGE_THROW_IF(std::abs(m) > 10, "--misalignments: " << m << " deg is beyond +-10 deg");
  }
  return plan;
}

// The synthetic distance and misalignment sweeps, then the rendered distance sweep.
std::vector<Row> RunSweeps(const MeasureArgs* args, const evaluation::SceneAndModel& loaded,
                           const MeasurePlan& plan, const Logger& log) {
  const Scene& scene = loaded.scene;
  const std::shared_ptr<const cad::Model>& model = loaded.model;
  const std::vector<double>& distances = plan.distances;
  const std::vector<double>& misalignments = plan.misalignments;
  const std::vector<double>& rendered = plan.rendered;
  std::vector<Row> rows;
  const size_t total = distances.size() * args->trials + misalignments.size() * args->trials +
                       rendered.size() * args->rendered_trials;
  ProgressBar bar("verge measure", !args->quiet);
  size_t done = 0;
  Rng place_rng(DeriveSeed(args->seed, 1000));

  auto run_sweep = [&](Observer observer, const std::vector<double>& values, bool misalign,
                       int trials) {
    if (values.empty() || trials == 0) return;
    // The calibration "before": the scene as given.
    SimulationRig rig0(model, scene, observer,
                       DeriveSeed(args->seed, observer == Observer::kRendered ? 7 : 8));
    log.Info(std::string("calibrating (") + ObserverName(observer) + ")");
    const Calibrated before = CalibrateAll(rig0, scene, DeriveSeed(args->seed, 9));
    VERGE_THROW_IF(!before.ok, "calibration failed: " << before.message);
    for (size_t vi = 0; vi < values.size(); ++vi) {
      const double value = values[vi];
      const double distance = misalign ? args->misalignment_distance : value;
      const double mis = misalign ? value : 0.0;
      Scene s = scene;
      if (mis != 0.0) {
        CameraImperfection left = scene.left;
        left.mount_ypr_deg.x() += mis;
        s = scene.WithImperfections(left, scene.right, scene.joint_zero);
      }
      const std::uint64_t vseed =
          DeriveSeed(args->seed, 100 * (vi + 1) + (misalign ? 50 : 0) +
                                     (observer == Observer::kRendered ? 7 : 0));
      std::unique_ptr<SimulationRig> rig_mis;
      Calibrated after = before;
      SimulationRig* rig = &rig0;
      if (mis != 0.0) {
        rig_mis = std::make_unique<SimulationRig>(model, s, observer, vseed);
        rig = rig_mis.get();
        after = CalibrateAll(*rig, s, DeriveSeed(vseed, 9));
        if (!after.ok) {
          log.Warning("calibration at misalignment " + std::to_string(mis) +
                      " deg failed: " + after.message);
          done += trials;
          continue;
        }
      }
      for (int t = 0; t < trials; ++t) {
        Placement place;
        if (!FindPlacement(*model, s, distance, place_rng, &place)) {
          log.Warning("no junction placement at " + std::to_string(distance) + " m");
        } else {
          MeasureOne(*rig, s, after, before, place, misalign ? "misalignment" : "distance",
                     distance, mis, t, misalign, DeriveSeed(vseed, 1 + t), &rows);
        }
        bar.Update(++done, total);
      }
    }
  };
  run_sweep(Observer::kSynthetic, distances, false, args->trials);
  run_sweep(Observer::kSynthetic, misalignments, true, args->trials);
  run_sweep(Observer::kRendered, rendered, false, args->rendered_trials);
  bar.Finish();
  return rows;
}

StatMap Aggregate(const std::vector<Row>& rows) {
  StatMap stats;
  for (const Row& r : rows) {
    const double key = r.sweep == "misalignment" ? r.misalignment_deg : r.distance_m;
    stats[{r.sweep, r.observer, r.method, key}].Add(r);
  }
  return stats;
}

// The tables on stdout (or the JSON with --json); returns the JSON of measure.json.
Json ReportMeasure(const MeasureArgs* args, const std::string& scene_path, const Scene& scene,
                   const std::vector<Row>& rows, const StatMap& stats) {
  const double b = scene.truth.geometry.baseline_m;
  Json out_json = Json::array();
  auto paper = [](const std::string& method, double d) -> std::string {
    if (method.rfind("verging", 0) == 0) {
      if (d >= 2.5) return "~5 %";
      if (d <= 1.5) return "~10 %";
      return "";
    }
    if (method == "formula1") return "~20 %";
    return "";
  };
  if (!args->json) {
    std::printf(
        "verge measure: %s; baseline %.3f m; centring noise %.2f px; vergence "
        "resolution %.3f deg\n",
        scene_path.c_str(), b, scene.centring_noise_px, RadToDeg(scene.spec.resolution_rad[2]));
    std::printf(
        "range error = |p - c| - |p_true - c| (c: cyclopean point), 3-D error = "
        "|p - p_true|; limit = depth sigma of docs/method.md\n");
  }
  std::string last_block;
  for (const auto& [key, st] : stats) {
    const auto& [sweep, observer, method, value] = key;
    const double dist = sweep == "misalignment" ? args->misalignment_distance : value;
    const double limit = DepthSigmaLimit(dist, b, scene.spec.resolution_rad[2],
                                         scene.centring_noise_px, scene.nominal.left.fx);
    Json j;
    j["sweep"] = sweep;
    j["observer"] = observer;
    j["method"] = method;
    j[sweep == "misalignment" ? "misalignment_deg" : "distance_m"] = value;
    j["n"] = st.n;
    j["ok"] = st.ok;
    j["range_rms_mm"] = 1e3 * st.Rms();
    j["range_mean_mm"] = 1e3 * st.Mean();
    j["range_std_mm"] = 1e3 * st.Std();
    j["err3d_mean_mm"] = 1e3 * st.Mean3d();
    j["err3d_percent"] = st.Pct();
    j["limit_mm"] = 1e3 * limit;
    j["rms_over_limit"] = st.Rms() / limit;
    j["iterations"] = st.ok ? st.sum_it / st.ok : NAN;
    j["head_time_s"] = st.ok ? st.sum_t / st.ok : NAN;
    out_json.push_back(j);
    if (args->json) continue;
    const std::string block = sweep + "/" + observer;
    if (block != last_block) {
      std::printf(
          "\n[%s sweep, %s observer%s]\n", sweep.c_str(), observer.c_str(),
          sweep == "misalignment"
              ? Format(", %.2f m, extra left-camera yaw", args->misalignment_distance).c_str()
              : "");
      std::printf("%-14s %7s %5s %10s %10s %10s %10s %8s %9s %7s %6s %7s %8s\n", "method",
                  sweep == "misalignment" ? "mis deg" : "dist m", "ok", "rng rms mm", "rng mean",
                  "rng std", "3d mean mm", "3d %", "limit mm", "x limit", "iter", "time s",
                  "paper");
      last_block = block;
    }
    std::printf(
        "%-14s %7.2f %2d/%-2d %10.2f %10.2f %10.2f %10.2f %8.2f %9.2f %7.2f %6.1f %7.2f "
        "%8s\n",
        method.c_str(), value, st.ok, st.n, 1e3 * st.Rms(), 1e3 * st.Mean(), 1e3 * st.Std(),
        1e3 * st.Mean3d(), st.Pct(), 1e3 * limit, st.Rms() / limit, st.ok ? st.sum_it / st.ok : NAN,
        st.ok ? st.sum_t / st.ok : NAN, paper(method, dist).c_str());
  }
  // Pooled over the distance sweep: the RMS of (range error / limit) and the mean 3-D
  // error in percent, per observer and method (the "within 1.5 times the limit").
  // n, ok, sum (range error / limit)^2, sum 3-D %, sum (3-D error / limit)^2
  std::map<std::pair<std::string, std::string>, std::array<double, 5>> pooled;
  for (const Row& r : rows) {
    if (r.sweep != "distance") continue;
    auto& a = pooled[{r.observer, r.method}];
    a[0] += 1;
    if (!r.ok) continue;
    a[1] += 1;
    a[2] += std::pow(r.range_err_m / r.limit_m, 2);
    a[3] += 100.0 * r.err3d_m / r.range_m;
    a[4] += std::pow(r.err3d_m / r.limit_m, 2);
  }
  Json pooled_json = Json::array();
  if (!args->json && !pooled.empty()) {
    std::printf("\n[distance sweep pooled: RMS of range error / limit over every fixation]\n");
    std::printf("%-10s %-14s %9s %14s %14s %10s\n", "observer", "method", "ok", "range / limit",
                "3-D / limit", "3d mean %");
  }
  for (const auto& [key, a] : pooled) {
    const double ratio = a[1] > 0 ? std::sqrt(a[2] / a[1]) : NAN;
    const double pct = a[1] > 0 ? a[3] / a[1] : NAN;
    const double ratio3d = a[1] > 0 ? std::sqrt(a[4] / a[1]) : NAN;
    pooled_json.push_back({{"observer", key.first},
                           {"method", key.second},
                           {"n", static_cast<int>(a[0])},
                           {"ok", static_cast<int>(a[1])},
                           {"range_rms_over_limit", ratio},
                           {"err3d_rms_over_limit", ratio3d},
                           {"err3d_percent", pct}});
    if (!args->json) {
      std::printf("%-10s %-14s %4d/%-4d %14.2f %14.2f %10.2f\n", key.first.c_str(),
                  key.second.c_str(), static_cast<int>(a[1]), static_cast<int>(a[0]), ratio,
                  ratio3d, pct);
    }
  }
  Json all;
  all["cells"] = out_json;
  all["pooled"] = pooled_json;
  if (args->json) std::printf("%s\n", all.dump(2).c_str());

  return all;
}

// measure.csv, measure.json and the plots into --out.
void WriteMeasureOutputs(const MeasureArgs* args, const Scene& scene, const std::vector<Row>& rows,
                         const StatMap& stats, const Json& all) {
  const double b = scene.truth.geometry.baseline_m;
  if (!args->out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(args->out, ec);
    VERGE_THROW_IF(ec, args->out << ": cannot create the output folder (" << ec.message() << ")");
    {
      std::ofstream csv(args->out + "/measure.csv");
      VERGE_THROW_IF(!csv, args->out << "/measure.csv: cannot write");
      csv << "sweep,observer,method,distance_m,range_m,misalignment_deg,trial,status,ok,"
             "iterations,frames,head_time_s,err3d_m,range_err_m,sigma_m,limit_m,message\n";
      for (const Row& r : rows) {
        csv << r.sweep << ',' << r.observer << ',' << r.method << ',' << r.distance_m << ','
            << r.range_m << ',' << r.misalignment_deg << ',' << r.trial << ',' << r.status << ','
            << (r.ok ? 1 : 0) << ',' << r.iterations << ',' << r.frames << ',' << r.head_time_s
            << ',' << r.err3d_m << ',' << r.range_err_m << ',' << r.sigma_m << ',' << r.limit_m
            << ",\"" << CsvQuoted(r.message) << "\"\n";
      }
    }
    WriteJsonFile(args->out + "/measure.json", all);
    // Plot 1: range RMS error vs distance, per method, with the limit.
    for (const std::string observer : {"synthetic", "rendered"}) {
      Plot p;
      p.title = std::string("Range error vs distance (") + observer + " observer)";
      p.xlabel = "distance (m)";
      p.ylabel = "RMS range error (mm, log)";
      p.log_y = true;
      for (const std::string& m : kMethods) {
        PlotSeries s;
        s.name = m;
        for (const auto& [key, st] : stats) {
          if (std::get<0>(key) != "distance" || std::get<1>(key) != observer ||
              std::get<2>(key) != m || st.ok == 0) {
            continue;
          }
          s.x.push_back(std::get<3>(key));
          s.y.push_back(1e3 * std::max(st.Rms(), 1e-5));
        }
        if (!s.x.empty()) p.series.push_back(s);
      }
      if (p.series.empty()) continue;
      PlotSeries lim, lim15;
      lim.name = "physical limit (docs/method.md)";
      lim15.name = "1.5 x limit";
      lim.style = PlotSeries::Style::kLine;
      lim15.style = PlotSeries::Style::kDashed;
      lim.color = lim15.color = {0, 0, 0};
      for (double d = 0.5; d <= 4.21; d += 0.1) {
        const double l = DepthSigmaLimit(d, b, scene.spec.resolution_rad[2],
                                         scene.centring_noise_px, scene.nominal.left.fx);
        lim.x.push_back(d), lim.y.push_back(1e3 * l);
        lim15.x.push_back(d), lim15.y.push_back(1.5e3 * l);
      }
      p.series.push_back(lim);
      p.series.push_back(lim15);
      WritePlotPng(p, args->out + "/error_vs_distance_" + observer + ".png");
    }
    // Plot 2: signed mean range error vs misalignment (Fig. 8 style).
    {
      Plot p;
      p.title = Format("Range error vs left-camera yaw misalignment at %.1f m (synthetic)",
                       args->misalignment_distance);
      p.xlabel = "extra left-camera yaw (deg)";
      p.ylabel = "mean range error (mm), bars: std";
      for (const std::string& m : kMethods) {
        PlotSeries s;
        s.name = m;
        for (const auto& [key, st] : stats) {
          if (std::get<0>(key) != "misalignment" || std::get<2>(key) != m || st.ok == 0) continue;
          s.x.push_back(std::get<3>(key));
          s.y.push_back(1e3 * st.Mean());
          s.y_error.push_back(std::isfinite(st.Std()) ? 1e3 * st.Std() : 0.0);
        }
        if (!s.x.empty()) p.series.push_back(s);
      }
      if (!p.series.empty()) WritePlotPng(p, args->out + "/error_vs_misalignment.png");
    }
    // Plot 3: 3-D error in percent of the distance, with the paper's figures.
    {
      Plot p;
      p.title = "3-D error in % of the distance, with the paper's experimental figures";
      p.xlabel = "distance (m)";
      p.ylabel = "mean 3-D error (% of distance, log)";
      p.log_y = true;
      for (const std::string observer : {"synthetic", "rendered"}) {
        for (const std::string& m : kMethods) {
          PlotSeries s;
          s.name = m + " (" + observer + ")";
          s.style = observer == std::string("rendered") ? PlotSeries::Style::kPoints
                                                        : PlotSeries::Style::kLinePoints;
          for (const auto& [key, st] : stats) {
            if (std::get<0>(key) != "distance" || std::get<1>(key) != observer ||
                std::get<2>(key) != m || st.ok == 0) {
              continue;
            }
            s.x.push_back(std::get<3>(key));
            s.y.push_back(std::max(st.Pct(), 1e-4));
          }
          if (!s.x.empty()) p.series.push_back(s);
        }
      }
      PlotSeries pv, pp;
      pv.name = "paper: verging (10 % at 1 m, 5 % at >= 3 m)";
      pv.x = {1.0, 3.0, 4.0};
      pv.y = {10.0, 5.0, 5.0};
      pv.style = PlotSeries::Style::kDashed;
      pv.color = {0, 0, 0};
      pp.name = "paper: photogrammetry (~20 %)";
      pp.x = {1.0, 4.0};
      pp.y = {20.0, 20.0};
      pp.style = PlotSeries::Style::kDashed;
      pp.color = {120, 120, 120};
      p.series.push_back(pv);
      p.series.push_back(pp);
      WritePlotPng(p, args->out + "/percent_vs_distance.png");
    }
    if (!args->quiet)
      std::fprintf(stderr, "verge measure: wrote %s/{measure.csv,measure.json,*.png}\n",
                   args->out.c_str());
  }
}

}  // namespace

CommandJob SetupMeasure(CLI::App& sub) {
  auto args = std::make_shared<MeasureArgs>();
  AddMeasureOptions(sub, args.get());
  return [args]() -> int {
    const MeasurePlan plan = ParsePlan(args.get());
    const std::string scene_path = args->scene.empty() ? DefaultScenePath() : args->scene;
    const Logger log = StderrLogger(args->quiet ? LogLevel::kWarning : LogLevel::kInfo);
    const evaluation::SceneAndModel loaded = evaluation::LoadSceneAndModel(scene_path);
    const std::vector<Row> rows = RunSweeps(args.get(), loaded, plan, log);
    const StatMap stats = Aggregate(rows);
    const Json all = ReportMeasure(args.get(), scene_path, loaded.scene, rows, stats);
    WriteMeasureOutputs(args.get(), loaded.scene, rows, stats, all);
    return 0;
  };
}

}  // namespace verge::cli
