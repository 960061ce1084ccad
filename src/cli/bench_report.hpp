// What `verge bench` prints and draws from the results of verge::evaluation: the walk
// Monte Carlo's table and plots, the single-junction study's report, CSV, JSON and plots.
#pragma once

#include <string>
#include <vector>

#include "verge/evaluation/junction_study.hpp"
#include "verge/evaluation/walk_bench.hpp"

namespace verge::cli::bench {

using namespace ::verge::evaluation;

// The summary table of the walk Monte Carlo (one row per method, statuses, NEES band,
// false accepts).
std::string SummaryTable(const BenchResult& result);
// The plots (error vs distance, vs misalignment, CDFs, top view) into `dir`; returns the
// files written. `scene_path` supplies the model whose feature lines the top view draws.
std::vector<std::string> WriteBenchPlots(const BenchResult& result, const std::string& dir,
                                         const std::string& scene_path);

// `verge bench`'s exit status for a finished walk Monte Carlo: 0, or kFalseAcceptExit when
// any method has a false accept (an OK fix beyond the gates), after every output is written,
// so that a script or CI job running the bench fails on the one result that must not occur.
constexpr int kFalseAcceptExit = 3;
int WalkExitCode(const BenchResult& result);

// The single-junction study's report: Fig. 8 and the section IV table.
std::string PaperReport(const PaperResult& r);
// paper_measurements.csv, paper.json and (plots) paper_fig8.png, paper_table.png.
std::vector<std::string> WritePaperOutputs(const PaperResult& r, const std::string& dir,
                                           bool plots);

}  // namespace verge::cli::bench
