// `verge localize` as a user runs it (src/cli/localize_command.cpp) on the bundled walk with
// the geometric measurer: --target-sigma and --head-budget end each fix early and say so,
// every fix reports its head time beside its motion bound, --time-plot writes the anytime
// curve; --survey writes the as-built survey of a walk; quantities with units are parsed or
// refused by name.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "cli_util.hpp"
#include "commands.hpp"
#include "run_command.hpp"
#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"
#include "verge/common/units.hpp"

namespace verge::cli {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

// `verge localize ARGS...`: its stdout.
std::string RunLocalize(const std::vector<std::string>& args, int* code) {
  return RunSubcommand("localize", &SetupLocalize, args, code);
}

TEST(ParseQuantity, UnitsAndKinds) {
  double v = 0;
  QuantityKind k = QuantityKind::kTime;
  EXPECT_TRUE(ParseQuantity("1mm", "--x", &v, &k));
  EXPECT_DOUBLE_EQ(v, 1e-3);
  EXPECT_EQ(k, QuantityKind::kLength);
  EXPECT_TRUE(ParseQuantity("0.02 deg", "--x", &v, &k));
  EXPECT_DOUBLE_EQ(v, DegToRad(0.02));
  EXPECT_EQ(k, QuantityKind::kAngle);
  EXPECT_FALSE(ParseQuantity("2.5", "--x", &v, &k));  // bare: no unit, no kind
  EXPECT_DOUBLE_EQ(v, 2.5);
  EXPECT_DOUBLE_EQ(ParseQuantity("500ms", QuantityKind::kTime, "--x"), 0.5);
  EXPECT_DOUBLE_EQ(ParseQuantity("5", QuantityKind::kTime, "--x"), 5.0);
  EXPECT_THAT([] { ParseQuantity("5 furlongs", QuantityKind::kLength, "--head-budget"); },
              ThrowsMessage<Error>(HasSubstr("--head-budget: unknown unit 'furlongs'")));
  EXPECT_THAT([] { ParseQuantity("1mm", QuantityKind::kTime, "--head-budget"); },
              ThrowsMessage<Error>(HasSubstr("is not a time")));
  EXPECT_THAT([] { ParseQuantity("nan s", QuantityKind::kTime, "--head-budget"); },
              ThrowsMessage<Error>(HasSubstr("not a number")));
}

TEST(LocalizeCommand, BadAnytimeOptionsAreNamed) {
  int code = 0;
  EXPECT_THAT(
      [&] {
        RunLocalize({"--simulation", "geometric", "-q", "--target-sigma", "1s"}, &code);
      },
      ThrowsMessage<Error>(HasSubstr("--target-sigma: '1s' is a time")));
  EXPECT_THAT(
      [&] {
        RunLocalize({"--simulation", "geometric", "-q", "--target-sigma", "1"}, &code);
      },
      ThrowsMessage<Error>(HasSubstr("needs its unit")));
  EXPECT_THAT(
      [&] {
        RunLocalize({"--simulation", "geometric", "-q", "--head-budget", "-2s"}, &code);
      },
      ThrowsMessage<Error>(HasSubstr("--head-budget: '-2s' must be positive")));
}

// The TUM estimate holds usable fixes only: a stop the head cannot see the structure from
// (50 m outside the mockup) is LOST, in the JSON with its status, and not in the estimate
// file that evo reads; the truth file keeps every stop.
// A stop's "carried" is a boolean; anything else is refused naming the file and the field,
// and so is a bad --recover.
TEST(LocalizeCommand, ABadCarriedStopOrRecoveryIsNamed) {
  const std::string dir = test::MakeTempDir("localize_carried");
  const std::string walk = dir + "/walk.json";
  {
    std::ofstream f(walk);
    f << R"({"scene": ")" << VERGE_DATASETS_DIR << R"(/mockup/scene.json",
      "stops": [{"t": 0.0, "pose": {"xyz": [-0.6, -1.2, 0.0], "rpy_deg": [0, 0, 70]}},
                {"t": 5.0, "pose": {"xyz": [0.6, 0.6, 0.0], "rpy_deg": [0, 0, -20]},
                 "carried": "yes"}]})";
  }
  int code = 0;
  EXPECT_THAT(
      [&] {
        RunLocalize({walk, "--simulation", "geometric", "-q"}, &code);
      },
      ThrowsMessage<Error>(AllOf(HasSubstr(walk), HasSubstr("carried"))));
  EXPECT_THAT(
      [&] {
        RunLocalize({"--simulation", "geometric", "-q", "--recover", "2s"}, &code);
      },
      ThrowsMessage<Error>(HasSubstr("--recover")));
  // Yaw, then roll and pitch: a third angle or a second length is refused.
  EXPECT_THAT(
      [&] {
        RunLocalize({"--simulation", "geometric", "-q", "--recover", "2m,45deg,2deg,1deg"}, &code);
      },
      ThrowsMessage<Error>(AllOf(HasSubstr("--recover"), HasSubstr("three angles"))));
  EXPECT_THAT(
      [&] {
        RunLocalize({"--simulation", "geometric", "-q", "--recover", "2m,1m"}, &code);
      },
      ThrowsMessage<Error>(AllOf(HasSubstr("--recover"), HasSubstr("two lengths"))));
}

TEST(LocalizeCommand, TumEstimateHoldsOnlyUsableFixes) {
  const std::string dir = test::MakeTempDir("localize_tum");
  const std::string walk = dir + "/walk.json";
  {
    std::ofstream f(walk);
    f << R"({"scene": ")" << VERGE_DATASETS_DIR << R"(/mockup/scene.json", "seed": 3,
      "initial_guess": {"error_xyz": [0.02, 0.0, 0.0], "error_rpy_deg": [0, 0, 0.5],
                        "sigma_translation_m": 0.05, "sigma_rotation_deg": 1.0},
      "stops": [{"t": 0.0, "pose": {"xyz": [-0.6, -1.2, 0.0], "rpy_deg": [0, 0, 70]}},
                {"t": 5.0, "pose": {"xyz": [50.0, 50.0, 0.0], "rpy_deg": [0, 0, 70]}}]})";
  }
  int code = -1;
  const Json out =
      Json::parse(RunLocalize({walk, "--simulation", "geometric", "-q", "--json", "--out",
                               dir + "/est.tum", "--truth-out", dir + "/truth.tum"},
                              &code));
  ASSERT_EQ(code, 0);
  ASSERT_EQ(out["stops"].size(), 2u);
  EXPECT_EQ(out["stops"][0]["status"], "OK");
  EXPECT_EQ(out["stops"][1]["status"], "LOST");
  auto lines = [](const std::string& path) {
    std::ifstream f(path);
    std::vector<std::string> rows;
    for (std::string line; std::getline(f, line);)
      if (!line.empty() && line[0] != '#') rows.push_back(line);
    return rows;
  };
  const std::vector<std::string> est = lines(dir + "/est.tum");
  ASSERT_EQ(est.size(), 1u);
  EXPECT_EQ(est[0].rfind("0.000000 ", 0), 0u) << est[0];  // the stop at t = 0
  EXPECT_EQ(lines(dir + "/truth.tum").size(), 2u);
}

// A bundled walk (8 stops; the mockup and the tank) on the geometric measurer, once in full
// and once with a 5 s head budget: every stop whose fix ran the fine stage alone stops by
// the budget and keeps it up to one visit (a stop whose covariance is wider than the fine
// windows, such as the first, runs the coarse stage, which a budget does not cover); head
// time is never under the motion bound; every fix stays OK and honest.
class LocalizeWalk : public ::testing::TestWithParam<const char*> {};

TEST_P(LocalizeWalk, HeadBudgetEndsEachTrackedFixWithinItsBudget) {
  const std::string walk = std::string(VERGE_DATASETS_DIR) + "/" + GetParam();
  int code = -1;
  const Json full =
      Json::parse(RunLocalize({walk, "--simulation", "geometric", "-q", "--json"}, &code));
  ASSERT_EQ(code, 0);
  const std::string dir = test::MakeTempDir("localize");
  const std::string plot = dir + "/anytime.png";
  const Json budget = Json::parse(RunLocalize({walk, "--simulation", "geometric", "-q", "--json",
                                               "--head-budget", "5s", "--time-plot", plot},
                                              &code));
  ASSERT_EQ(code, 0);
  ASSERT_EQ(full["stops"].size(), budget["stops"].size());
  int budgeted = 0;
  for (size_t k = 0; k < budget["stops"].size(); ++k) {
    SCOPED_TRACE("stop " + std::to_string(k));
    const Json& f = full["stops"][k];
    const Json& b = budget["stops"][k];
    EXPECT_NE(f["stop"], "head_budget");
    for (const Json* s : {&f, &b}) {
      EXPECT_GT((*s)["motion_bound_s"].get<double>(), 0.0);
      EXPECT_LE((*s)["motion_bound_s"].get<double>(), (*s)["head_time_s"].get<double>());
    }
    EXPECT_EQ(b["status"], "OK") << b["reason"];
    bool fine_only = true;
    for (const Json& j : b["junctions"]) {
      const std::string status = j["status"];
      fine_only = fine_only && status.rfind("coarse_", 0) != 0 && status.rfind("probe_", 0) != 0;
    }
    if (!fine_only) continue;
    ++budgeted;
    double longest = 0.0;
    for (const Json& j : f["junctions"]) {
      longest = std::max(longest, j["head_time_s"].get<double>());
    }
    EXPECT_EQ(b["stop"], "head_budget");
    EXPECT_LE(b["head_time_s"].get<double>(), 5.0 + longest);
    EXPECT_LT(b["head_time_s"].get<double>(), f["head_time_s"].get<double>());
    // The anytime curve ends at the fix: its last error is the stop's.
    ASSERT_FALSE(b["progress"].empty());
    EXPECT_NEAR(b["progress"].back()["error_mm"].get<double>(), b["error_mm"].get<double>(), 1e-9);
  }
  EXPECT_GE(budgeted, 4);  // half the stops or more track within the fine windows
  EXPECT_LT(budget["summary"]["head_time_s"].get<double>(),
            0.8 * full["summary"]["head_time_s"].get<double>());
  // Fewer junctions, a wider covariance, still honest: the mean NEES of 8 fixes inside
  // [2, 12], wider than the 0.1 % - 99.9 % band [2.9, 10.5] of a mean of 8 chi2_6.
  EXPECT_GT(budget["summary"]["mean_nees"].get<double>(), 2.0);
  EXPECT_LT(budget["summary"]["mean_nees"].get<double>(), 12.0);
  std::ifstream png(plot, std::ios::binary);
  ASSERT_TRUE(png) << plot;
  char magic[4] = {};
  png.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

// The same walk planned by information per second (--plan per-second): every fix OK and
// honest in less head time, for an RMS error close to the d-optimal plan's. The seeded walks
// give 0.59 (mockup) and 0.79 (tank) of the head time for 1.0 and 1.1 times the RMS
// (docs/localization.md); the test leaves a tenth of margin on the time, half on the error.
TEST_P(LocalizeWalk, PerSecondPlanSpendsLessHeadTimeForACloseError) {
  const std::string walk = std::string(VERGE_DATASETS_DIR) + "/" + GetParam();
  int code = -1;
  const Json full =
      Json::parse(RunLocalize({walk, "--simulation", "geometric", "-q", "--json"}, &code));
  ASSERT_EQ(code, 0);
  const Json fast = Json::parse(RunLocalize(
      {walk, "--simulation", "geometric", "-q", "--json", "--plan", "per-second"}, &code));
  ASSERT_EQ(code, 0);
  const Json& f = full["summary"];
  const Json& p = fast["summary"];
  EXPECT_EQ(p["ok"], fast["stops"].size());
  EXPECT_LT(p["head_time_s"].get<double>(), 0.9 * f["head_time_s"].get<double>());
  EXPECT_LT(p["rms_translation_mm"].get<double>(), 1.5 * f["rms_translation_mm"].get<double>());
  EXPECT_GT(p["mean_nees"].get<double>(), 2.0);  // the band of the test above
  EXPECT_LT(p["mean_nees"].get<double>(), 12.0);
  EXPECT_THROW(RunLocalize({walk, "--simulation", "geometric", "-q", "--plan", "fast"}, &code),
               CLI::ValidationError);
}

// A kidnap (datasets/<env>/walk_kidnap.json: the robot carried about 2 m while its odometry
// reports no motion): without --recover the fix where it lands is not OK (the old place is
// searched) and no later fix is usable; with --recover 2m,45deg an unusable stop is tried
// again from the widened estimate, the robot is OK again at the kidnap stop or the one after
// (docs/localization.md "Recovering a lost robot"), and every fix that comes out OK is right
// (within the 99 % ellipsoid of its covariance and 1 cm / 1 deg: the false-accept rule of
// verge bench).
TEST_P(LocalizeWalk, AKidnapIsNeverAWrongFixAndRecoveryFindsTheRobot) {
  const std::string env = std::string(GetParam()).substr(0, std::string(GetParam()).find('/'));
  const std::string walk = std::string(VERGE_DATASETS_DIR) + "/" + env + "/walk_kidnap.json";
  std::ifstream file(walk);
  ASSERT_TRUE(file) << walk;
  const Json walk_stops = Json::parse(file)["stops"];
  for (const bool recover : {false, true}) {
    SCOPED_TRACE(recover ? "--recover" : "no recovery");
    std::vector<std::string> args = {walk, "--simulation", "geometric", "-q", "--json"};
    if (recover) args.insert(args.end(), {"--recover", "2m,45deg"});
    int code = -1;
    const Json out = Json::parse(RunLocalize(args, &code));
    ASSERT_EQ(code, 0);  // the stops before the kidnap are usable
    const Json& stops = out["stops"];
    ASSERT_EQ(stops.size(), walk_stops.size());
    size_t carried = 0;
    while (carried < walk_stops.size() && !walk_stops[carried].value("carried", false)) ++carried;
    ASSERT_LT(carried + 1, stops.size());
    int ok_after = 0;
    for (size_t k = 0; k < stops.size(); ++k) {
      SCOPED_TRACE("stop " + std::to_string(k));
      if (stops[k]["status"] != "OK") continue;
      EXPECT_LT(stops[k]["nees"].get<double>(), 16.81);  // chi2_6(0.99)
      EXPECT_LT(stops[k]["error_mm"].get<double>(), 10.0);
      EXPECT_LT(stops[k]["error_deg"].get<double>(), 1.0);
      ok_after += k > carried ? 1 : 0;
    }
    if (!recover) {
      EXPECT_NE(stops[carried]["status"], "OK");
      EXPECT_EQ(stops[carried]["attempts"], 1);
      EXPECT_EQ(ok_after, 0);
    } else {
      EXPECT_TRUE(stops[carried]["status"] == "OK" || stops[carried + 1]["status"] == "OK")
          << stops[carried]["reason"] << "\n"
          << stops[carried + 1]["reason"];
      // The first attempt, from the old place, cannot be usable: the stop was tried again.
      EXPECT_EQ(stops[carried]["attempts"], 2);
    }
  }
}

std::string WalkName(const ::testing::TestParamInfo<const char*>& info) {
  const std::string path = info.param;
  return path.substr(0, path.find('/'));
}
INSTANTIATE_TEST_SUITE_P(Bundled, LocalizeWalk,
                         ::testing::Values("mockup/walk.json", "tank/walk.json"), WalkName);

// The as-built survey of the bundled survey walks (scene_as_built.json: parts within 1 mm /
// 0.05 deg except one 2 cm off, three 5-6 mm off and one missing): each environment's
// 2 cm part is displaced by the part test in a fix and flagged by the survey with its
// shift within 6 mm (4 sigma of the ~1.5 mm the survey reports) of the truth, the missing
// part is unseen, and at most two parts within tolerance are flagged (the flag's 1 % false
// alarm over ~25 parts is 0.25 expected; the pooled fixes are not independent, so two).
struct SurveyCase {
  const char* walk;
  int displaced_part;  // shifted 2 cm along y
  double shift_y_mm;
  int missing_part;
  std::vector<int> listed;  // every listed part
};

class LocalizeSurvey : public ::testing::TestWithParam<SurveyCase> {};

TEST_P(LocalizeSurvey, FlagsTheDisplacedPartAndFindsTheMissingOne) {
  const SurveyCase& c = GetParam();
  const std::string dir = test::MakeTempDir("localize_survey");
  int code = 0;
  const Json j =
      Json::parse(RunLocalize({std::string(VERGE_DATASETS_DIR) + "/" + c.walk, "--simulation",
                               "geometric", "--json", "-q", "--survey", dir},
                              &code));
  EXPECT_EQ(code, 0);
  bool displaced_in_a_fix = false;
  for (const Json& stop : j["stops"])
    if (stop.contains("parts"))
      for (const Json& p : stop["parts"])
        displaced_in_a_fix |= p["part"] == c.displaced_part && p["displaced"].get<bool>();
  EXPECT_TRUE(displaced_in_a_fix);
  const Json& survey = j["survey"];
  bool flagged = false, unseen = false;
  int other_flags = 0;
  for (const Json& p : survey["parts"]) {
    const int id = p["part"].get<int>();
    if (id == c.displaced_part) {
      flagged = p["flagged"].get<bool>();
      EXPECT_NEAR(p["shift_mm"][1].get<double>(), c.shift_y_mm, 6.0);
      EXPECT_NEAR(p["truth"]["shift_mm"][1].get<double>(), c.shift_y_mm, 1e-9);
    }
    if (id == c.missing_part) {
      unseen = p["unseen"].get<bool>();
      EXPECT_TRUE(p["truth"]["missing"].get<bool>());
    }
    if (std::find(c.listed.begin(), c.listed.end(), id) == c.listed.end())
      other_flags += p["flagged"].get<bool>() ? 1 : 0;
  }
  EXPECT_TRUE(flagged);
  EXPECT_TRUE(unseen);
  EXPECT_LE(other_flags, 2);
  // The files of the inspection record.
  std::ifstream csv(dir + "/survey.csv");
  ASSERT_TRUE(csv);
  std::string header;
  std::getline(csv, header);
  EXPECT_THAT(header, HasSubstr("shift_x_mm"));
  EXPECT_THAT(header, HasSubstr("truth_missing"));
  for (const char* png : {"/survey_top.png", "/survey_side.png"}) {
    std::ifstream f(dir + png, std::ios::binary);
    ASSERT_TRUE(f) << png;
    char magic[4] = {};
    f.read(magic, 4);
    EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  }
}

std::string SurveyName(const ::testing::TestParamInfo<SurveyCase>& info) {
  const std::string path = info.param.walk;
  return path.substr(0, path.find('/'));
}
INSTANTIATE_TEST_SUITE_P(
    Bundled, LocalizeSurvey,
    ::testing::Values(SurveyCase{"mockup/survey.json", 7, 20.0, 75, {7, 75, 3, 5, 81}},
                      SurveyCase{"tank/survey.json", 35, -20.0, 24, {35, 24, 36, 26, 22}}),
    SurveyName);

TEST(LocalizeCommand, ASurveyNeedsAModelTolerance) {
  int code = 0;
  EXPECT_THAT(
      [&] {
        RunLocalize({"--simulation", "geometric", "-q", "--survey",
                     test::MakeTempDir("localize_survey_exact")},
                    &code);
      },
      ThrowsMessage<Error>(HasSubstr("--survey: the localiser takes the CAD as exact")));
}

}  // namespace
}  // namespace verge::cli
