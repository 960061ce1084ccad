#include "cli_util.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdlib>
#include <vector>

#include <CLI/CLI.hpp>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge::cli {

std::string DatasetsDir() {
  if (const char* env = std::getenv("VERGE_DATASETS")) return env;
  return VERGE_DATASETS_DIR;
}
std::string DefaultScenePath() { return DatasetsDir() + "/mockup/scene.json"; }
std::string DefaultSequencePath() { return DatasetsDir() + "/mockup/walk.json"; }
std::string DefaultModelPath() { return DatasetsDir() + "/mockup/mockup.obj"; }

Logger StderrLogger(LogLevel min_level) {
  Logger logger;
  logger.min_level = min_level;
  logger.sink = [](LogLevel level, const std::string& message) {
    std::fprintf(stderr, "verge: %s: %s\n", LogLevelName(level), message.c_str());
  };
  return logger;
}

ProgressBar::ProgressBar(std::string label, bool enabled)
    : label_(std::move(label)),
      enabled_(enabled),
      tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Update(double done, size_t total, const std::string& detail) {
  if (!enabled_ || total == 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  const auto now = std::chrono::steady_clock::now();
  const double fraction = std::clamp(done / static_cast<double>(total), 0.0, 1.0);
  const int percent = static_cast<int>(100.0 * fraction);
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const bool complete = fraction >= 1.0;
  // Time left from the rate so far; none before the first step.
  std::string eta;
  if (!complete && fraction > 0.0)
    eta = Format(" ~%.0fs left", elapsed * (1.0 - fraction) / fraction);
  const std::string count =
      done == std::floor(done) ? Format("%.0f/%zu", done, total) : Format("%.1f/%zu", done, total);
  const std::string tail = detail.empty() ? "" : " " + detail;
  if (tty_) {
    if (!complete && now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    const int width = 30;
    const int filled = static_cast<int>(width * fraction);
    // \033[K clears what a longer previous line left.
    std::fprintf(stderr, "\r%s [%s%s] %s %3d%% %.1fs%s%s\033[K", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                 count.c_str(), percent, elapsed, eta.c_str(), tail.c_str());
    if (complete) std::fprintf(stderr, "\n");
  } else {
    // One line per 10 % so that logs stay short.
    if (percent / 10 == last_percent_ / 10 && !complete) return;
    std::fprintf(stderr, "%s: %s (%d%%) %.1fs%s%s\n", label_.c_str(), count.c_str(), percent,
                 elapsed, eta.c_str(), tail.c_str());
  }
  last_percent_ = percent;
  if (complete) finished_ = true;
  std::fflush(stderr);
}

ProgressCallback ProgressBar::Callback() {
  return [this](size_t done, size_t total, const std::string&) { Update(done, total); };
}

void ProgressBar::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (enabled_ && tty_ && !finished_ && last_percent_ >= 0) std::fprintf(stderr, "\n");
  finished_ = true;
}

bool ParseQuantity(const std::string& text, const std::string& what, double* value,
                   QuantityKind* kind) {
  struct Unit {
    const char* name;
    QuantityKind kind;
    double scale;
  };
  static const Unit kUnits[] = {{"m", QuantityKind::kLength, 1.0},
                                {"cm", QuantityKind::kLength, 1e-2},
                                {"mm", QuantityKind::kLength, 1e-3},
                                {"rad", QuantityKind::kAngle, 1.0},
                                {"mrad", QuantityKind::kAngle, 1e-3},
                                {"deg", QuantityKind::kAngle, DegToRad(1.0)},
                                {"mdeg", QuantityKind::kAngle, DegToRad(1e-3)},
                                {"s", QuantityKind::kTime, 1.0},
                                {"ms", QuantityKind::kTime, 1e-3},
                                {"min", QuantityKind::kTime, 60.0}};
  const char* begin = text.c_str();
  char* end = nullptr;
  const double number = std::strtod(begin, &end);
  VERGE_THROW_IF(end == begin || !std::isfinite(number),
                 what << ": '" << text << "' is not a number with a unit (e.g. 1mm, 0.02deg, 5s)");
  std::string unit(end);
  unit.erase(0, unit.find_first_not_of(' '));
  unit.erase(unit.find_last_not_of(' ') + 1);
  if (unit.empty()) {
    *value = number;
    return false;
  }
  for (const Unit& u : kUnits) {
    if (unit == u.name) {
      *value = number * u.scale;
      *kind = u.kind;
      return true;
    }
  }
  throw Error(what + ": unknown unit '" + unit + "' in '" + text +
              "' (lengths m, cm, mm; angles rad, mrad, deg, mdeg; times s, ms, min)");
}

double ParseQuantity(const std::string& text, QuantityKind kind, const std::string& what) {
  double value = 0.0;
  QuantityKind got = kind;
  if (ParseQuantity(text, what, &value, &got)) {
    static const char* const kNames[] = {"a length", "an angle", "a time"};
    VERGE_THROW_IF(got != kind,
                   what << ": '" << text << "' is not " << kNames[static_cast<int>(kind)]);
  }
  return value;
}

void ForEachQuantity(const std::string& text, const std::string& what,
                     const std::string& unit_example, const std::string& empty_example,
                     const std::function<void(const std::string&, double, QuantityKind)>& use) {
  std::stringstream in(text);
  std::string token;
  bool any = false;
  while (std::getline(in, token, ',')) {
    double value = 0.0;
    QuantityKind kind = QuantityKind::kLength;
    VERGE_THROW_IF(!ParseQuantity(token, what, &value, &kind),
                   what << ": '" << token << "' needs its unit (e.g. " << unit_example << ")");
    use(token, value, kind);
    any = true;
  }
  VERGE_THROW_IF(!any, what << ": empty (e.g. " << empty_example << ")");
}

void ParseLengthAndAngle(const std::string& text, const std::string& what, double* length_m,
                         double* angle_rad) {
  *length_m = 0.0;
  *angle_rad = 0.0;
  if (text == "none") return;
  ForEachQuantity(
      text, what, "3mm or 0.2deg", "3mm,0.2deg or none",
      [&](const std::string& token, double value, QuantityKind kind) {
        VERGE_THROW_IF(!(value >= 0), what << ": '" << token << "' must not be negative");
        VERGE_THROW_IF(kind == QuantityKind::kTime,
                       what << ": '" << token << "' is a time; give a length, an angle or both");
        *(kind == QuantityKind::kLength ? length_m : angle_rad) = value;
      });
}

void ParseRecover(const std::string& text, const std::string& what, double* length_m,
                  double* yaw_rad, double* tilt_rad) {
  *length_m = 0.0;
  *yaw_rad = 0.0;
  if (text == "none") return;
  int lengths = 0;
  int angles = 0;
  ForEachQuantity(text, what, "2m or 45deg", "2m,45deg or 2m,45deg,2deg or none",
                  [&](const std::string& token, double value, QuantityKind kind) {
                    VERGE_THROW_IF(!(value >= 0),
                                   what << ": '" << token << "' must not be negative");
                    VERGE_THROW_IF(kind == QuantityKind::kTime,
                                   what << ": '" << token << "' is a time; give a length and "
                                        << "one or two angles (yaw, then roll and pitch)");
                    if (kind == QuantityKind::kLength) {
                      VERGE_THROW_IF(++lengths > 1, what << ": '" << text << "' has two lengths");
                      *length_m = value;
                    } else {
                      ++angles;
                      VERGE_THROW_IF(angles > 2, what << ": '" << text
                                                      << "' has three angles (yaw, then roll and "
                                                         "pitch)");
                      *(angles == 1 ? yaw_rad : tilt_rad) = value;
                    }
                  });
}

std::string Format(const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  va_list copy;
  va_copy(copy, args);
  const int n = std::vsnprintf(nullptr, 0, fmt, copy);
  va_end(copy);
  std::vector<char> buf(static_cast<size_t>(n > 0 ? n : 0) + 1);
  std::vsnprintf(buf.data(), buf.size(), fmt, args);
  va_end(args);
  return std::string(buf.data(), static_cast<size_t>(n > 0 ? n : 0));
}

cad::ImportOptions ModelImportArgs::ImportOptions() const {
  cad::ImportOptions options;
  if (!unit.empty()) options.unit = cad::ParseLengthUnit(unit);
  options.up_axis = cad::ParseUpAxis(up_axis);
  return options;
}

void AddModelImportOptions(CLI::App& sub, ModelImportArgs* args) {
  sub.add_option("--unit", args->unit,
                 "Unit of the file's coordinates: m, cm or mm (default: the unit the file "
                 "declares, COLLADA <unit> or FBX UnitScaleFactor; metres when it declares none)")
      ->check(CLI::IsMember({"m", "cm", "mm"}));
  sub.add_option("--up-axis", args->up_axis,
                 "Axis of the file that points up: as-written (default: the file's coordinates are "
                 "the model frame), x, y, z, or declared (COLLADA <up_axis>, FBX UpAxis, glTF +y); "
                 "x or y is rotated onto +z")
      ->check(CLI::IsMember({"as-written", "x", "y", "z", "declared"}))
      ->capture_default_str();
}

}  // namespace verge::cli
