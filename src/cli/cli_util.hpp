// Helpers shared by the subcommands: where the bundled data lives, a logger and a progress
// bar on stderr, number formatting.
#pragma once

#include <chrono>
#include <cstdio>
#include <functional>
#include <mutex>
#include <string>

#include "verge/cad/import.hpp"
#include "verge/common/log.hpp"

namespace CLI {
class App;
}  // namespace CLI

namespace verge::cli {

// Folder of the bundled datasets: $VERGE_DATASETS if set, else the source tree's datasets/.
std::string DatasetsDir();
// The bundled mockup scene and walk.
std::string DefaultScenePath();
std::string DefaultSequencePath();
std::string DefaultModelPath();

// Logger printing "verge: <level>: message" on stderr for levels >= min_level.
Logger StderrLogger(LogLevel min_level = LogLevel::kInfo);

// A progress bar on stderr, redrawn at most 10 times a second; plain lines (one per 10 %) when
// stderr is not a terminal. Thread-safe.
class ProgressBar {
 public:
  explicit ProgressBar(std::string label, bool enabled = true);
  ~ProgressBar();
  // `done` of `total` steps (fractional within a step), with the time so far, the time left
  // at the rate so far, and an optional detail ("stop 3, junction 5").
  void Update(double done, size_t total, const std::string& detail = "");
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

// A quantity as a user types it, its unit attached or after a space ("1mm", "0.02 deg",
// "5s"), in the code's units: metres, radians, seconds. A bare number is in that unit.
// Units: length m, cm, mm; angle rad, mrad, deg, mdeg; time s, ms, min.
enum class QuantityKind { kLength, kAngle, kTime };
// Its kind from its unit (a bare number has none: false). Throws verge::Error naming `what`
// and the text when it is not a finite number with one of the units above.
bool ParseQuantity(const std::string& text, const std::string& what, double* value,
                   QuantityKind* kind);
// The same, of a required kind (a bare number taken in that kind's unit).
double ParseQuantity(const std::string& text, QuantityKind kind, const std::string& what);
// Each comma-separated quantity of `text`, in order, to `use` (token, value, kind). Throws
// verge::Error naming `what` when a token has no unit ("needs its unit (e.g.
// UNIT_EXAMPLE)") or there is none ("empty (e.g. EMPTY_EXAMPLE)").
void ForEachQuantity(const std::string& text, const std::string& what,
                     const std::string& unit_example, const std::string& empty_example,
                     const std::function<void(const std::string&, double, QuantityKind)>& use);
// A length and an angle, comma-separated, each with its unit, in either order ("3mm,0.2deg";
// one alone leaves the other 0); "none" gives both 0. Throws verge::Error naming `what` on
// a negative value, a time, a missing unit or an empty text.
void ParseLengthAndAngle(const std::string& text, const std::string& what, double* length_m,
                         double* angle_rad);
// --recover's text: a length (x and y), an angle (the yaw) and optionally a second angle
// (roll and pitch), each with its unit, the angles in that order ("2m,45deg" or
// "2m,45deg,2deg"); *tilt_rad keeps its value when no second angle is given. "none" gives
// length and yaw 0 (recovery off). Throws verge::Error naming `what` on a negative value, a
// time, a third angle, a second length, a missing unit or an empty text.
void ParseRecover(const std::string& text, const std::string& what, double* length_m,
                  double* yaw_rad, double* tilt_rad);

// How a subcommand that reads a CAD model imports it, as the user gives it: --unit (empty:
// the unit the file declares) and --up-axis (cad::ParseUpAxis's names).
struct ModelImportArgs {
  std::string unit;
  std::string up_axis = "as-written";
  // The import options they give (the others at their defaults).
  cad::ImportOptions ImportOptions() const;
};
// Adds --unit and --up-axis, in that order, writing into `args` (which must outlive `sub`).
void AddModelImportOptions(CLI::App& sub, ModelImportArgs* args);

// printf-style formatting into a std::string.
std::string Format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

}  // namespace verge::cli
