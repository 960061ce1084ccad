// Helpers shared by the subcommands: where the bundled data lives, a logger and a progress
// bar on stderr, number formatting.
#pragma once

#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>

#include "verge/common/log.hpp"

namespace verge::cli {

// Folder of the bundled datasets: $VERGE_DATASETS if set, else the source tree's datasets/.
std::string DatasetsDir();
// The bundled mockup scene and walk.
std::string DefaultScenePath();
std::string DefaultSequencePath();
std::string DefaultModelPath();

// Logger printing "verge: <level>: message" on stderr for levels >= min_level.
Logger StderrLogger(LogLevel min_level = LogLevel::kInfo);

// A progress bar on stderr, redrawn at most 10 times a second; plain lines when stderr is
// not a terminal. Thread-safe.
class ProgressBar {
 public:
  explicit ProgressBar(std::string label, bool enabled = true);
  ~ProgressBar();
  void Update(size_t done, size_t total);
  ProgressCallback Callback();
  void Finish();

 private:
  std::string label_;
  bool enabled_;
  bool tty_;
  bool finished_ = false;
  int last_percent_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mutex_;
};

// printf-style formatting into a std::string.
std::string Format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

}  // namespace verge::cli
