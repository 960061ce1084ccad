// What `verge bench` prints and draws from the results of verge::evaluation: the walk
// Monte Carlo's table and plots, the single-junction study's report, CSV, JSON and plots.
#pragma once

#include <string>
#include <vector>

#include "verge/common/json.hpp"
#include "verge/evaluation/junction_study.hpp"
#include "verge/evaluation/walk_bench.hpp"

namespace verge::cli::bench {

// The summary table of the walk Monte Carlo (one row per method, statuses, NEES band,
// false accepts).
std::string SummaryTable(const evaluation::BenchResult& result);
// The plots (error vs distance, vs misalignment, CDFs, top view) into `dir`; returns the
// files written. `scene_path` supplies the model whose feature lines the top view draws.
std::vector<std::string> WriteBenchPlots(const evaluation::BenchResult& result,
                                         const std::string& dir, const std::string& scene_path);

// `verge bench`'s exit status for a finished walk Monte Carlo: 0, or kFalseAcceptExit when
// any method's false accepts are beyond chance (FalseAcceptsBeyondChance: a fix beyond the
// absolute gate, or more beyond the Mahalanobis gate than an honest covariance explains),
// after every output is written, so that a script or CI job fails on a covariance that lies.
constexpr int kFalseAcceptExit = 3;
int WalkExitCode(const evaluation::BenchResult& result);

// The single-junction study's report: Fig. 8 and the section IV table.
std::string PaperReport(const evaluation::PaperResult& r);
// What paper.json holds: Fig. 8 and the table with the paper's claims beside them.
Json PaperJson(const evaluation::PaperResult& r);
// paper_measurements.csv, paper.json and (plots) paper_fig8.png, paper_table.png.
std::vector<std::string> WritePaperOutputs(const evaluation::PaperResult& r, const std::string& dir,
                                           bool plots);

}  // namespace verge::cli::bench
