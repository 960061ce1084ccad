// Logging and progress without global state: the library never prints. Every algorithm
// that wants to say something takes a Logger (in its options); the host decides where
// messages go by setting the sink. A default-constructed Logger drops everything.
// Thread safety: a Logger is a value; calling it from several threads is safe only if the
// sink the host installed is.
#pragma once

#include <cstddef>
#include <functional>
#include <sstream>
#include <string>

namespace verge {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };
const char* LogLevelName(LogLevel level);

using LogSink = std::function<void(LogLevel level, const std::string& message)>;

struct Logger {
  LogSink sink;
  LogLevel min_level = LogLevel::kInfo;

  bool enabled(LogLevel level) const { return sink && level >= min_level; }
  void Log(LogLevel level, const std::string& message) const {
    if (enabled(level)) sink(level, message);
  }
  void Debug(const std::string& m) const { Log(LogLevel::kDebug, m); }
  void Info(const std::string& m) const { Log(LogLevel::kInfo, m); }
  void Warning(const std::string& m) const { Log(LogLevel::kWarning, m); }
  void Error(const std::string& m) const { Log(LogLevel::kError, m); }
};

// Progress of a long job: `done` of `total` units finished, `what` says which job.
using ProgressCallback = std::function<void(size_t done, size_t total, const std::string& what)>;

}  // namespace verge
