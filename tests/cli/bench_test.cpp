// `verge bench` as a user runs it (src/cli/bench_command.cpp): the walk table names every
// method and the false-accept count; --paper on a small setting prints a section IV table
// whose verging column is filled; --shard and --merge print the unsharded table; --as-built
// keeps the scene's listed parts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

#include "bench_report.hpp"
#include "commands.hpp"
#include "run_command.hpp"
#include "support/test_support.hpp"
#include "verge/common/error.hpp"
#include "verge/common/json.hpp"

namespace verge::cli {
namespace {

// `verge bench ARGS...`: its stdout.
std::string RunBenchCommand(const std::vector<std::string>& args, int* code) {
  return RunSubcommand("bench", &SetupBench, args, code);
}

// `first`, then one geometric trial of `stops` stops from a 5 cm / 1.5 deg guess with the
// true head, verging only, one thread, bench.json on stdout, no plots, output in `dir`.
std::vector<std::string> OneTrialJson(std::vector<std::string> first, int stops,
                                      const std::string& dir) {
  first.insert(first.end(),
               {"--trials", "1", "--stops", std::to_string(stops), "--methods", "verging",
                "--head-calibration", "truth", "--guess-error", "0.05", "--guess-rotation", "1.5",
                "--threads", "1", "--json", "--quiet", "--no-plots", "--out", dir});
  return first;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

std::vector<std::string> Words(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// `verge bench --paper` on one misalignment, two junctions per bin, one calibrated rig. The
// section IV table rows read "range n verging paper photogr. paper triang. limit" with a
// two-word range label ("~1 m"); the
// verging cell is a number (not "-") in at least two bins, between 0 and 5 % of the
// distance, and n counts its OK fixations.
TEST(BenchCommand, PaperTableHasAVergingColumn) {
  const std::string out = test::MakeTempDir("bench_paper_cli");
  int code = -1;
  const std::string text = RunBenchCommand(
      {"--paper", "--paper-misalignments", "0", "--paper-junctions", "2", "--paper-repeats", "1",
       "--threads", "2", "--quiet", "--no-plots", "--simulation", "synthetic", "--out", out},
      &code);
  ASSERT_EQ(code, 0) << text;
  const std::vector<std::string> lines = Lines(text);
  const auto head = std::find_if(lines.begin(), lines.end(), [](const std::string& l) {
    return l.rfind("Section IV table", 0) == 0;
  });
  ASSERT_NE(head, lines.end()) << text;
  int filled = 0;
  for (auto it = head + 2; it != lines.end() && it < head + 5; ++it) {
    const std::vector<std::string> w = Words(*it);
    ASSERT_EQ(w.size(), 9u) << *it;
    SCOPED_TRACE(*it);
    if (w[3] == "-") continue;
    ++filled;
    EXPECT_GT(std::stoi(w[2]), 0);
    const double v = std::stod(w[3]);
    EXPECT_GT(v, 0.0);
    EXPECT_LT(v, 5.0);
  }
  EXPECT_GE(filled, 2) << text;
}

// The summary table of the walk, unsharded and from two merged shards: the same lines but
// the first (wall time, threads) and for the cpu_s column (wall-clock compute time).
TEST(BenchCommand, MergedShardsPrintTheUnshardedTable) {
  const std::string dir = test::MakeTempDir("bench_shard_cli");
  // clang-format off
  const std::vector<std::string> common = {
      "--trials", "2", "--stops", "1", "--head-calibration", "truth",
      "--guess-error", "0.05", "--guess-rotation", "1.5",
      "--seed", std::to_string(test::TestSeed(5)), "--quiet", "--no-plots", "--threads", "2"};
  // clang-format on
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> v = common;
    v.insert(v.end(), extra.begin(), extra.end());
    return v;
  };
  int code = -1;
  const std::string whole = RunBenchCommand(with({"--out", dir + "/whole"}), &code);
  ASSERT_EQ(code, 0);
  for (int k = 1; k <= 2; ++k) {
    RunBenchCommand(with({"--shard", std::to_string(k) + "/2", "--out", dir + "/shards"}), &code);
    ASSERT_EQ(code, 0);
  }
  const std::string merged = RunBenchCommand(
      {"--merge", dir + "/shards", "--quiet", "--no-plots", "--out", dir + "/merged"}, &code);
  ASSERT_EQ(code, 0);
  const std::vector<std::string> a = Lines(whole), b = Lines(merged);
  ASSERT_EQ(a.size(), b.size()) << whole << "\n" << merged;
  ASSERT_GT(a.size(), 3u);
  // The column of cpu_s, the one wall-clock column of the method rows, from the header.
  const std::vector<std::string> header = Words(a[1]);
  const auto cpu = std::find(header.begin(), header.end(), "cpu_s");
  ASSERT_NE(cpu, header.end()) << a[1];
  const long cpu_column = cpu - header.begin();
  for (size_t i = 1; i < a.size(); ++i) {
    std::vector<std::string> wa = Words(a[i]), wb = Words(b[i]);
    if (i == 1) {
      EXPECT_EQ(wa.back(), "FALSE");
    }
    if (i >= 2 && i <= 3) {  // method rows: drop cpu_s
      ASSERT_EQ(wa.size(), header.size()) << a[i];
      ASSERT_EQ(wb.size(), header.size()) << b[i];
      wa.erase(wa.begin() + cpu_column);
      wb.erase(wb.begin() + cpu_column);
    }
    EXPECT_EQ(wa, wb) << "line " << i << ":\n" << a[i] << "\n" << b[i];
  }
  std::string lower = whole;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  EXPECT_NE(lower.find("verging"), std::string::npos);
  EXPECT_NE(lower.find("photogrammetry"), std::string::npos);
  EXPECT_NE(lower.find("false accepts"), std::string::npos) << whole;
}

// --as-built sets the sigmas of the scene's as-built block and keeps what it lists: on the
// mockup's survey walk the 2 cm frame (part 7) and the missing bracket (part 75) are in the
// trial's world, and the survey finds them against it.
TEST(BenchCommand, AsBuiltSigmasKeepTheScenesListedParts) {
  const std::string dir = test::MakeTempDir("bench_as_built_cli");
  int code = -1;
  const Json j = Json::parse(RunBenchCommand(
      OneTrialJson({"--sequence", std::string(VERGE_DATASETS_DIR) + "/mockup/survey.json",
                    "--as-built", "2mm,0.1deg"},
                   3, dir),
      &code));
  ASSERT_TRUE(j.contains("survey")) << j.dump();
  bool frame = false, bracket = false;
  for (const Json& r : j["survey"]) {
    if (r["part"] == 7) frame = std::abs(r["truth_shift_m"].get<double>() - 0.02) < 1e-9;
    if (r["part"] == 75) bracket = r["truth_missing"].get<bool>();
  }
  EXPECT_TRUE(frame);
  EXPECT_TRUE(bracket);
  std::ifstream csv(dir + "/survey.csv");
  EXPECT_TRUE(csv) << dir << "/survey.csv";
}

// --recover's three sigmas reach the run (bench.json's options): the tilt when given, its
// 2 deg default when not.
TEST(BenchCommand, RecoverGivesItsSigmasToTheRun) {
  for (const std::string recover : {"2m,45deg,3deg", "1.5m,30deg"}) {
    SCOPED_TRACE(recover);
    const std::string dir = test::MakeTempDir("bench_recover_cli");
    int code = -1;
    const Json j =
        Json::parse(RunBenchCommand(OneTrialJson({"--recover", recover}, 1, dir), &code));
    const Json& o = j["options"];
    const bool tilt_given = recover == "2m,45deg,3deg";
    EXPECT_NEAR(o["lost_sigma_translation_m"].get<double>(), tilt_given ? 2.0 : 1.5, 1e-12);
    EXPECT_NEAR(o["lost_sigma_rotation_deg"].get<double>(), tilt_given ? 45.0 : 30.0, 1e-9);
    EXPECT_NEAR(o["lost_sigma_tilt_deg"].get<double>(), tilt_given ? 3.0 : 2.0, 0.001);
  }
}

TEST(BenchCommand, BadShardIsNamed) {
  int code = -1;
  EXPECT_THROW(RunBenchCommand({"--shard", "4/3", "--trials", "3", "--quiet", "--out",
                                test::MakeTempDir("bench_bad_shard_cli")},
                               &code),
               Error);
  EXPECT_THROW(RunBenchCommand({"--merge", "/nonexistent/shards", "--quiet", "--out",
                                test::MakeTempDir("bench_bad_merge_cli")},
                               &code),
               Error);
}

TEST(BenchCommand, AFalseAcceptBeyondChanceIsANonZeroExit) {
  evaluation::BenchResult r;
  r.summaries.resize(2);
  r.summaries[0].method = localization::Method::kVerging;
  r.summaries[1].method = localization::Method::kPhotogrammetry;
  r.summaries[0].ok = r.summaries[1].ok = 40;
  EXPECT_EQ(bench::WalkExitCode(r), 0);
  // One fix of 40 beyond the Mahalanobis gate is chance (10 % of honest runs): exit 0.
  r.summaries[1].false_accepts = r.summaries[1].false_accepts_mahalanobis = 1;
  EXPECT_EQ(bench::WalkExitCode(r), 0);
  // One beyond the absolute gate is not.
  r.summaries[1].false_accepts_gate = 1;
  EXPECT_EQ(bench::WalkExitCode(r), bench::kFalseAcceptExit);
  EXPECT_NE(bench::kFalseAcceptExit, 1);  // not "bad input"
  EXPECT_NE(bench::kFalseAcceptExit, 2);  // not "bad usage"
}

// A head file from `verge calibrate` is what the bench's software believes: the trials run
// on the scene's own head (the one calibrated), every fix is OK within the limits of a
// calibrated head, and the JSON records the file. A missing file is an error naming it.
TEST(BenchCommand, TakesAHeadFileFromCalibrate) {
  const std::string cal = test::MakeTempDir("bench_head_file_cal");
  int code = -1;
  RunSubcommand(
      "calibrate", &SetupCalibrate,
      {"--simulation", "synthetic", "-q", "--views", "6", "--mount-views", "8", "--out", cal},
      &code);
  ASSERT_EQ(code, 0);
  const std::string head = cal + "/head.json";
  const Json j =
      Json::parse(RunBenchCommand({"--head-calibration", head, "--trials", "2", "--stops", "3",
                                   "--methods", "verging", "--threads", "2", "-q", "--json",
                                   "--no-plots", "--out", test::MakeTempDir("bench_head_file")},
                                  &code));
  ASSERT_EQ(code, 0);
  EXPECT_EQ(j["options"]["head_calibration"], "given");
  EXPECT_EQ(j["options"]["head_calibration_file"], head);
  ASSERT_EQ(j["fixes"].size(), 6u);
  for (const Json& f : j["fixes"]) {
    EXPECT_EQ(f["status"], "OK") << f["reason"];
    // The head every trial runs is the scene's own: the conditions do not vary.
    EXPECT_EQ(f["left_ypr_deg"], j["fixes"][0]["left_ypr_deg"]);
    EXPECT_EQ(f["focal_scale"], j["fixes"][0]["focal_scale"]);
  }
  EXPECT_EQ(j["summaries"][0]["false_accepts"], 0);
  EXPECT_THAT(
      [&] {
        RunBenchCommand({"--head-calibration", cal + "/none.json", "-q", "--out", cal}, &code);
      },
      testing::ThrowsMessage<Error>(testing::HasSubstr(cal + "/none.json")));
}

}  // namespace
}  // namespace verge::cli
