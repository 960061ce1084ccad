#include "verge/evaluation/bench_shards.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <set>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::evaluation {

namespace {

constexpr const char* kFormat = "verge-bench-shard";
constexpr int kVersion = 1;

// Doubles exactly: finite values as JSON numbers (shortest round-trip form), the others as
// the strings "inf", "-inf", "nan".
Json Num(double v) {
  if (std::isfinite(v)) return Json(v);
  if (std::isnan(v)) return Json("nan");
  return Json(v > 0 ? "inf" : "-inf");
}
double NumFrom(const Json& j, const std::string& source, const char* key) {
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    if (s == "inf") return std::numeric_limits<double>::infinity();
    if (s == "-inf") return -std::numeric_limits<double>::infinity();
    if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
  }
  throw Error(source + ": '" + key + "' is not a number");
}
template <int N>
Json Vector(const Eigen::Matrix<double, N, 1>& v) {
  Json a = Json::array();
  for (int i = 0; i < N; ++i) a.push_back(Num(v[i]));
  return a;
}
template <typename M>
Json Matrix(const M& m) {  // column-major
  Json a = Json::array();
  for (int i = 0; i < m.size(); ++i) a.push_back(Num(m.data()[i]));
  return a;
}
template <typename M>
void MatrixFrom(const Json& j, const std::string& source, const char* key, M* m) {
  VERGE_THROW_IF(!j.is_array() || static_cast<int>(j.size()) != m->size(),
                 source << ": '" << key << "' must be an array of " << m->size() << " numbers");
  for (int i = 0; i < m->size(); ++i) m->data()[i] = NumFrom(j[i], source, key);
}
const Json& At(const Json& j, const std::string& source, const char* key) {
  VERGE_THROW_IF(!j.is_object() || !j.contains(key), source << ": missing '" << key << "'");
  return j.at(key);
}
const Json& ArrayAt(const Json& j, const std::string& source, const char* key) {
  const Json& v = At(j, source, key);
  VERGE_THROW_IF(!v.is_array(), source << ": '" << key << "' must be an array");
  return v;
}
double D(const Json& j, const std::string& source, const char* key) {
  return NumFrom(At(j, source, key), source, key);
}
int I(const Json& j, const std::string& source, const char* key) {
  const Json& v = At(j, source, key);
  VERGE_THROW_IF(!v.is_number_integer(), source << ": '" << key << "' must be an integer");
  return v.get<int>();
}
std::string S(const Json& j, const std::string& source, const char* key) {
  const Json& v = At(j, source, key);
  VERGE_THROW_IF(!v.is_string(), source << ": '" << key << "' must be a string");
  return v.get<std::string>();
}
bool B(const Json& j, const std::string& source, const char* key) {
  const Json& v = At(j, source, key);
  VERGE_THROW_IF(!v.is_boolean(), source << ": '" << key << "' must be true or false");
  return v.get<bool>();
}

// A method named in a shard file: `where` names the file and the field.
localization::Method MethodFrom(const std::string& name, const std::string& where) {
  try {
    return localization::ParseMethod(name);
  } catch (const Error& e) {
    throw Error(where, e.what());
  }
}

// BenchOptions::as_built and ::model_tolerance: null when unset (the scene's); angles in
// radians (exact).
Json AsBuiltJson(const std::optional<simulation::AsBuiltSpec>& a) {
  if (!a) return Json(nullptr);
  Json parts = Json::array();
  for (const simulation::PartDeviation& d : a->parts)
    parts.push_back(Json{{"part", d.part},
                         {"shift_m", Vector<3>(d.shift_m)},
                         {"rotation_rad", Vector<3>(d.rotation_rad)},
                         {"missing", d.missing}});
  Json extra = Json::array();
  for (const simulation::ExtraBox& b : a->extra)
    extra.push_back(Json{{"min_m", Vector<3>(b.min_m)}, {"max_m", Vector<3>(b.max_m)}});
  return Json{{"part_shift_sigma_m", Num(a->part_shift_sigma_m)},
              {"part_rotation_sigma_rad", Num(a->part_rotation_sigma_rad)},
              {"seed", a->seed},
              {"parts", parts},
              {"extra", extra}};
}
Json ModelToleranceJson(const std::optional<localization::ModelTolerance>& t) {
  if (!t) return Json(nullptr);
  return Json{{"part_shift_sigma_m", Num(t->part_shift_sigma_m)},
              {"part_rotation_sigma_rad", Num(t->part_rotation_sigma_rad)}};
}
Vec3 Vec3From(const Json& j, const std::string& source, const char* key) {
  Vec3 v;
  MatrixFrom(At(j, source, key), source, key, &v);
  return v;
}
std::optional<simulation::AsBuiltSpec> AsBuiltFrom(const Json& j, const std::string& src) {
  if (j.is_null()) return std::nullopt;
  simulation::AsBuiltSpec a;
  a.part_shift_sigma_m = D(j, src, "part_shift_sigma_m");
  a.part_rotation_sigma_rad = D(j, src, "part_rotation_sigma_rad");
  const Json& seed = At(j, src, "seed");
  VERGE_THROW_IF(!seed.is_number_unsigned(), src << ": 'seed' must be a non-negative integer");
  a.seed = seed.get<std::uint64_t>();
  const Json& parts = ArrayAt(j, src, "parts");
  for (size_t i = 0; i < parts.size(); ++i) {
    const std::string where = src + ": parts[" + std::to_string(i) + "]";
    simulation::PartDeviation d;
    d.part = I(parts[i], where, "part");
    d.shift_m = Vec3From(parts[i], where, "shift_m");
    d.rotation_rad = Vec3From(parts[i], where, "rotation_rad");
    d.missing = B(parts[i], where, "missing");
    a.parts.push_back(d);
  }
  const Json& extra = ArrayAt(j, src, "extra");
  for (size_t i = 0; i < extra.size(); ++i) {
    const std::string where = src + ": extra[" + std::to_string(i) + "]";
    a.extra.push_back({Vec3From(extra[i], where, "min_m"), Vec3From(extra[i], where, "max_m")});
  }
  a.Validate(src);
  return a;
}
std::optional<localization::ModelTolerance> ModelToleranceFrom(const Json& j,
                                                               const std::string& src) {
  if (j.is_null()) return std::nullopt;
  localization::ModelTolerance t;
  t.part_shift_sigma_m = D(j, src, "part_shift_sigma_m");
  t.part_rotation_sigma_rad = D(j, src, "part_rotation_sigma_rad");
  try {
    t.Validate();
  } catch (const Error& e) {
    throw Error(src + ": " + e.what());
  }
  return t;
}

Json OptionsJson(const BenchOptions& o) {
  return Json{{"scene", o.scene_path},
              {"sequence", o.sequence_path},
              {"methods", MethodNames(o.methods)},
              {"engine", o.engine},
              {"trials", o.trials},
              {"seed", o.seed},
              {"max_stops", o.max_stops},
              {"guess_translation_m", Num(o.guess_translation_m)},
              {"guess_rotation_deg", Num(RadToDecimalDeg(o.guess_rotation_rad))},
              {"max_misalignment_deg", Num(RadToDecimalDeg(o.max_misalignment_rad))},
              {"max_focal_mismatch", Num(o.max_focal_mismatch)},
              {"max_principal_offset_px", Num(o.max_principal_offset_px)},
              {"max_k1", Num(o.max_k1)},
              {"max_joint_zero_deg", Num(RadToDecimalDeg(o.max_joint_zero_rad))},
              {"head_calibration", o.head_calibration},
              {"refine_calibration", o.refine_calibration},
              {"plan", localization::VisitPlanName(o.plan)},
              {"lost_sigma_translation_m", Num(o.lost_sigma_translation_m)},
              {"lost_sigma_rotation_deg", Num(RadToDecimalDeg(o.lost_sigma_rotation_rad))},
              {"lost_sigma_tilt_deg", Num(RadToDecimalDeg(o.lost_sigma_tilt_rad))},
              {"check_lines", o.check_lines},
              {"as_built", AsBuiltJson(o.as_built)},
              {"model_tolerance", ModelToleranceJson(o.model_tolerance)},
              {"gate_translation_m", Num(o.gate_translation_m)},
              {"gate_rotation_deg", Num(RadToDecimalDeg(o.gate_rotation_rad))},
              {"false_accept_probability", Num(o.false_accept_probability)},
              {"survey_displaced_m", Num(o.survey_displaced_m)},
              {"shard_index", o.shard_index},
              {"shard_count", o.shard_count}};
}

BenchOptions OptionsFrom(const Json& j, const std::string& src) {
  BenchOptions o;
  o.scene_path = S(j, src, "scene");
  o.sequence_path = S(j, src, "sequence");
  const Json& methods = ArrayAt(j, src, "methods");
  o.methods.clear();
  for (const Json& m : methods) {
    VERGE_THROW_IF(!m.is_string(), src << ": 'methods' must hold strings");
    o.methods.push_back(MethodFrom(m.get<std::string>(), src + ": 'methods'"));
  }
  o.engine = S(j, src, "engine");
  o.trials = I(j, src, "trials");
  const Json& seed = At(j, src, "seed");
  VERGE_THROW_IF(!seed.is_number_unsigned() && !seed.is_number_integer(),
                 src << ": 'seed' must be an integer");
  o.seed = seed.get<std::uint64_t>();
  o.max_stops = I(j, src, "max_stops");
  o.guess_translation_m = D(j, src, "guess_translation_m");
  o.guess_rotation_rad = DegToRad(D(j, src, "guess_rotation_deg"));
  o.max_misalignment_rad = DegToRad(D(j, src, "max_misalignment_deg"));
  o.max_focal_mismatch = D(j, src, "max_focal_mismatch");
  o.max_principal_offset_px = D(j, src, "max_principal_offset_px");
  o.max_k1 = D(j, src, "max_k1");
  o.max_joint_zero_rad = DegToRad(D(j, src, "max_joint_zero_deg"));
  o.head_calibration = S(j, src, "head_calibration");
  o.refine_calibration = B(j, src, "refine_calibration");
  if (j.contains("lost_sigma_translation_m"))
    o.lost_sigma_translation_m = D(j, src, "lost_sigma_translation_m");
  if (j.contains("lost_sigma_rotation_deg"))
    o.lost_sigma_rotation_rad = DegToRad(D(j, src, "lost_sigma_rotation_deg"));
  if (j.contains("lost_sigma_tilt_deg"))
    o.lost_sigma_tilt_rad = DegToRad(D(j, src, "lost_sigma_tilt_deg"));
  if (j.contains("check_lines")) o.check_lines = B(j, src, "check_lines");
  if (j.contains("as_built")) o.as_built = AsBuiltFrom(j.at("as_built"), src + ": 'as_built'");
  if (j.contains("model_tolerance"))
    o.model_tolerance = ModelToleranceFrom(j.at("model_tolerance"), src + ": 'model_tolerance'");
  if (j.contains("plan")) {
    try {
      o.plan = localization::ParseVisitPlan(S(j, src, "plan"));
    } catch (const Error& e) {
      throw Error(src + ": 'plan': " + e.what());
    }
  }
  o.gate_translation_m = D(j, src, "gate_translation_m");
  o.gate_rotation_rad = DegToRad(D(j, src, "gate_rotation_deg"));
  o.false_accept_probability = D(j, src, "false_accept_probability");
  if (j.contains("survey_displaced_m")) o.survey_displaced_m = D(j, src, "survey_displaced_m");
  o.shard_index = I(j, src, "shard_index");
  o.shard_count = I(j, src, "shard_count");
  return o;
}

Json FixJson(const FixRecord& f) {
  const TrialConditions& c = f.conditions;
  return Json{{"trial", f.trial},
              {"method", localization::MethodName(f.method)},
              {"stop", f.stop},
              {"timestamp_s", Num(f.timestamp_s)},
              {"status", FixStatusName(f.status)},
              {"reason", f.reason},
              {"truth", Matrix(f.truth.matrix())},
              {"estimate", Matrix(f.estimate.matrix())},
              {"covariance", Matrix(f.covariance)},
              {"translation_error_m", Num(f.translation_error_m)},
              {"rotation_error_deg", Num(f.rotation_error_deg)},
              {"error_tangent", Vector<6>(f.error_tangent)},
              {"sigma_translation_m", Num(f.sigma_translation_m)},
              {"sigma_rotation_deg", Num(f.sigma_rotation_deg)},
              {"nees", Num(f.nees)},
              {"junctions_used", f.junctions_used},
              {"junctions_rejected", f.junctions_rejected},
              {"junctions_tried", f.junctions_tried},
              {"head_time_s", Num(f.head_time_s)},
              {"motion_bound_s", Num(f.motion_bound_s)},
              {"compute_time_s", Num(f.compute_time_s)},
              {"distance_mean_m", Num(f.distance_mean_m)},
              {"distance_min_m", Num(f.distance_min_m)},
              {"distance_max_m", Num(f.distance_max_m)},
              {"false_accept_mahalanobis", f.false_accept_mahalanobis},
              {"false_accept_gate", f.false_accept_gate},
              {"conditions", Json{{"trial", c.trial},
                                  {"left_ypr_deg", Vector<3>(c.left_ypr_deg)},
                                  {"right_ypr_deg", Vector<3>(c.right_ypr_deg)},
                                  {"left_focal_scale", Num(c.left_focal_scale)},
                                  {"right_focal_scale", Num(c.right_focal_scale)},
                                  {"left_k1", Num(c.left_k1)},
                                  {"right_k1", Num(c.right_k1)},
                                  {"guess_error", Vector<6>(c.guess_error)}}}};
}

FixRecord FixFrom(const Json& j, const std::string& src) {
  FixRecord f;
  f.trial = I(j, src, "trial");
  f.method = MethodFrom(S(j, src, "method"), src + ": 'method'");
  f.stop = I(j, src, "stop");
  f.timestamp_s = D(j, src, "timestamp_s");
  try {
    f.status = ParseFixStatus(S(j, src, "status"));
  } catch (const Error& e) {
    throw Error(src + ": 'status'", e.what());
  }
  f.reason = S(j, src, "reason");
  Eigen::Matrix4d m;
  MatrixFrom(At(j, src, "truth"), src, "truth", &m);
  f.truth.matrix() = m;
  MatrixFrom(At(j, src, "estimate"), src, "estimate", &m);
  f.estimate.matrix() = m;
  MatrixFrom(At(j, src, "covariance"), src, "covariance", &f.covariance);
  f.translation_error_m = D(j, src, "translation_error_m");
  f.rotation_error_deg = D(j, src, "rotation_error_deg");
  MatrixFrom(At(j, src, "error_tangent"), src, "error_tangent", &f.error_tangent);
  f.sigma_translation_m = D(j, src, "sigma_translation_m");
  f.sigma_rotation_deg = D(j, src, "sigma_rotation_deg");
  f.nees = D(j, src, "nees");
  f.junctions_used = I(j, src, "junctions_used");
  f.junctions_rejected = I(j, src, "junctions_rejected");
  f.junctions_tried = I(j, src, "junctions_tried");
  f.head_time_s = D(j, src, "head_time_s");
  f.motion_bound_s = D(j, src, "motion_bound_s");
  f.compute_time_s = D(j, src, "compute_time_s");
  f.distance_mean_m = D(j, src, "distance_mean_m");
  f.distance_min_m = D(j, src, "distance_min_m");
  f.distance_max_m = D(j, src, "distance_max_m");
  f.false_accept_mahalanobis = B(j, src, "false_accept_mahalanobis");
  f.false_accept_gate = B(j, src, "false_accept_gate");
  const Json& c = At(j, src, "conditions");
  f.conditions.trial = I(c, src, "trial");
  MatrixFrom(At(c, src, "left_ypr_deg"), src, "left_ypr_deg", &f.conditions.left_ypr_deg);
  MatrixFrom(At(c, src, "right_ypr_deg"), src, "right_ypr_deg", &f.conditions.right_ypr_deg);
  f.conditions.left_focal_scale = D(c, src, "left_focal_scale");
  f.conditions.right_focal_scale = D(c, src, "right_focal_scale");
  f.conditions.left_k1 = D(c, src, "left_k1");
  f.conditions.right_k1 = D(c, src, "right_k1");
  MatrixFrom(At(c, src, "guess_error"), src, "guess_error", &f.conditions.guess_error);
  return f;
}

}  // namespace

Json SurveyRecordJson(const SurveyRecord& r) {
  return {{"trial", r.trial},
          {"method", localization::MethodName(r.method)},
          {"part", r.part},
          {"measured", r.measured},
          {"unseen", r.unseen},
          {"flagged", r.flagged},
          {"shift_m", Num(r.shift_m)},
          {"shift_error_m", Num(r.shift_error_m)},
          {"truth_shift_m", Num(r.truth_shift_m)},
          {"truth_tolerance_d2", Num(r.truth_tolerance_d2)},
          {"truth_missing", r.truth_missing}};
}

SurveyRecord SurveyRecordFrom(const Json& j, const std::string& src) {
  SurveyRecord r;
  r.trial = I(j, src, "trial");
  r.method = MethodFrom(S(j, src, "method"), src + ": 'method'");
  r.part = I(j, src, "part");
  r.measured = B(j, src, "measured");
  r.unseen = B(j, src, "unseen");
  r.flagged = B(j, src, "flagged");
  r.shift_m = D(j, src, "shift_m");
  r.shift_error_m = D(j, src, "shift_error_m");
  r.truth_shift_m = D(j, src, "truth_shift_m");
  r.truth_tolerance_d2 = D(j, src, "truth_tolerance_d2");
  r.truth_missing = B(j, src, "truth_missing");
  return r;
}

TrialRange ShardTrials(int trials, int shard_index, int shard_count) {
  VERGE_THROW_IF(shard_count < 1 || shard_count > trials,
                 "--shard: N must be in [1, trials = " << trials << "], got " << shard_count);
  VERGE_THROW_IF(shard_index < 0 || shard_index >= shard_count,
                 "--shard: K must be in [1, " << shard_count << "], got " << shard_index + 1);
  const long long t = trials;
  return {static_cast<int>(t * shard_index / shard_count),
          static_cast<int>(t * (shard_index + 1) / shard_count)};
}

std::string ShardFileName(int shard_index, int shard_count) {
  return "shard-" + std::to_string(shard_index + 1) + "-of-" + std::to_string(shard_count) +
         ".json";
}

Json ShardToJson(const BenchResult& shard) {
  Json j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["options"] = OptionsJson(shard.options);
  j["threads_used"] = shard.threads_used;
  j["wall_time_s"] = Num(shard.wall_time_s);
  j["fixes"] = Json::array();
  for (const FixRecord& f : shard.fixes) j["fixes"].push_back(FixJson(f));
  j["survey"] = Json::array();
  for (const SurveyRecord& r : shard.survey) j["survey"].push_back(SurveyRecordJson(r));
  return j;
}

void WriteShard(const std::string& path, const BenchResult& shard) {
  WriteJsonFile(path, ShardToJson(shard));
}

BenchResult ShardFromJson(const Json& j, const std::string& src) {
  VERGE_THROW_IF(!j.is_object() || !j.contains("format") || j["format"] != kFormat,
                 src << ": not a verge bench shard (no \"format\": \"" << kFormat << "\")");
  VERGE_THROW_IF(I(j, src, "version") != kVersion,
                 src << ": shard version " << j["version"] << ", this verge reads " << kVersion);
  BenchResult r;
  r.options = OptionsFrom(At(j, src, "options"), src);
  r.options.Validate();
  r.threads_used = I(j, src, "threads_used");
  r.wall_time_s = D(j, src, "wall_time_s");
  const Json& fixes = ArrayAt(j, src, "fixes");
  const TrialRange range =
      ShardTrials(r.options.trials, r.options.shard_index, r.options.shard_count);
  for (size_t i = 0; i < fixes.size(); ++i) {
    const std::string where = src + ": fixes[" + std::to_string(i) + "]";
    FixRecord f = FixFrom(fixes[i], where);
    VERGE_THROW_IF(f.trial < range.first || f.trial >= range.last,
                   where << ": trial " << f.trial << " is outside the shard's trials ["
                         << range.first << ", " << range.last << ")");
    VERGE_THROW_IF(std::find(r.options.methods.begin(), r.options.methods.end(), f.method) ==
                       r.options.methods.end(),
                   where << ": method '" << localization::MethodName(f.method)
                         << "' is not among the shard's methods");
    r.fixes.push_back(std::move(f));
  }
  r.summaries = Summarize(r.fixes, r.options.methods);
  if (j.contains("survey")) {
    const Json& survey = j["survey"];
    VERGE_THROW_IF(!survey.is_array(), src << ": 'survey' must be an array");
    for (size_t i = 0; i < survey.size(); ++i)
      r.survey.push_back(SurveyRecordFrom(survey[i], src + ": survey[" + std::to_string(i) + "]"));
  }
  r.survey_scores = ScoreSurveys(r);
  return r;
}

BenchResult ReadShard(const std::string& path) {
  JsonLimits limits;
  limits.max_bytes = std::size_t{1} << 30;  // 1 GiB: about a million fixes
  return ShardFromJson(ReadJsonFile(path, limits), path);
}

std::vector<std::string> FindShardFiles(const std::vector<std::string>& dirs) {
  namespace fs = std::filesystem;
  std::vector<std::string> files;
  for (const std::string& d : dirs) {
    std::error_code ec;
    if (fs::is_regular_file(d, ec)) {
      files.push_back(d);
      continue;
    }
    VERGE_THROW_IF(!fs::is_directory(d, ec), d << ": no such shard file or folder");
    std::vector<std::string> here;
    for (const fs::directory_entry& e : fs::directory_iterator(d, ec)) {
      const std::string name = e.path().filename().string();
      if (e.is_regular_file() && name.rfind("shard-", 0) == 0 && e.path().extension() == ".json")
        here.push_back(e.path().string());
    }
    VERGE_THROW_IF(ec, d << ": cannot list: " << ec.message());
    VERGE_THROW_IF(here.empty(), d << ": no shard-*.json in this folder");
    std::sort(here.begin(), here.end());
    files.insert(files.end(), here.begin(), here.end());
  }
  return files;
}

BenchResult MergeShards(const std::vector<BenchResult>& shards,
                        const std::vector<std::string>& sources) {
  VERGE_THROW_IF(shards.empty(), "--merge: no shards");
  VERGE_THROW_IF(sources.size() != shards.size(), "MergeShards: one source name per shard");
  const BenchOptions& first = shards.front().options;
  Json reference = OptionsJson(first);
  reference.erase("shard_index");
  std::vector<int> owner(first.shard_count, -1);
  BenchResult out;
  out.options = first;
  out.options.shard_index = 0;
  out.options.shard_count = 1;
  for (size_t s = 0; s < shards.size(); ++s) {
    const BenchOptions& o = shards[s].options;
    Json mine = OptionsJson(o);
    mine.erase("shard_index");
    for (auto it = reference.begin(); it != reference.end(); ++it)
      VERGE_THROW_IF(mine[it.key()] != it.value(),
                     sources[s] << ": option '" << it.key() << "' is " << mine[it.key()].dump()
                                << ", " << sources.front() << " has " << it.value().dump()
                                << " (shards of different runs)");
    int& slot = owner[o.shard_index];
    VERGE_THROW_IF(slot >= 0, sources[s] << ": shard " << o.shard_index + 1 << " of "
                                         << o.shard_count << " is also in " << sources[slot]);
    slot = static_cast<int>(s);
    out.fixes.insert(out.fixes.end(), shards[s].fixes.begin(), shards[s].fixes.end());
    out.survey.insert(out.survey.end(), shards[s].survey.begin(), shards[s].survey.end());
    out.wall_time_s += shards[s].wall_time_s;
    out.threads_used = std::max(out.threads_used, shards[s].threads_used);
  }
  for (int k = 0; k < first.shard_count; ++k)
    VERGE_THROW_IF(owner[k] < 0,
                   "--merge: shard " << k + 1 << " of " << first.shard_count << " is missing");
  SortFixes(first.methods, &out.fixes);
  out.summaries = Summarize(out.fixes, out.options.methods);
  // Trial order, as an unsharded run has it (a trial's records stay in their order).
  std::stable_sort(out.survey.begin(), out.survey.end(),
                   [](const SurveyRecord& a, const SurveyRecord& b) { return a.trial < b.trial; });
  out.survey_scores = ScoreSurveys(out);
  return out;
}

}  // namespace verge::evaluation
