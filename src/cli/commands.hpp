// The subcommands of `verge`. Each SetupX adds its options and flags to `sub` and returns
// the job to run after parsing. A job returns the process exit code: 0 on success, 1 on a
// failed job. Bad usage (exit 2) is caught by CLI11 before any job runs; bad input found by
// a job is a verge::Error that main turns into a message on stderr and exit code 1.
// Results go to stdout, messages and progress to stderr.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace verge::cli {

using CommandJob = std::function<int()>;

// The two output flags every subcommand takes, in one wording:
//   --json      the results as one JSON document on stdout instead of the table
//   -q,--quiet  no progress or info messages on stderr (warnings and errors stay)
inline CLI::Option* AddJsonFlag(CLI::App& sub, bool* json, const std::string& what) {
  return sub.add_flag("--json", *json, "Print " + what + " as one JSON document on stdout");
}
inline CLI::Option* AddQuietFlag(CLI::App& sub, bool* quiet) {
  return sub.add_flag("-q,--quiet", *quiet,
                      "No progress or info messages on stderr (warnings and errors stay)");
}

// --plan, for the commands that localise (LocalizerOptions::plan; VisitPlanName spells it).
inline CLI::Option* AddPlanOption(CLI::App& sub, std::string* plan) {
  return sub
      .add_option("--plan", *plan,
                  "How each fix plans its visits: d-optimal (the most information per "
                  "junction) or per-second (the most per second of head time: the nearest "
                  "informative junction next, a look in the current view before each slew, "
                  "and each junction's miss rate learned along the walk)")
      ->capture_default_str()
      ->check(CLI::IsMember({"d-optimal", "per-second"}));
}

// --recover, for the commands that walk (LocalizerOptions::lost_sigma_*; the text is parsed
// with ParseRecover).
inline CLI::Option* AddRecoverOption(CLI::App& sub, std::string* recover) {
  return sub.add_option("--recover", *recover,
                        "After a fix that is not usable, widen the tracked estimate by these "
                        "sigmas on x and y, on the yaw and (optional, 2deg unless given) on "
                        "roll and pitch (e.g. 2m,45deg or 2m,45deg,3deg) and localise the stop "
                        "again from there: a robot that slipped or was carried finds itself");
}

inline CLI::Option* AddCheckLinesOption(CLI::App& sub, bool* check_lines) {
  return sub.add_flag("--check-lines", *check_lines,
                      "Coarse stage: a measured junction matches a CAD junction only when its "
                      "lines lie along the junction's branches under the pose "
                      "(CoarseOptions::check_lines); measurers that report no lines are "
                      "matched by distance alone");
}

CommandJob SetupInspect(CLI::App& sub);    // verge inspect MODEL
CommandJob SetupMockup(CLI::App& sub);     // verge mockup --out FILE
CommandJob SetupView(CLI::App& sub);       // verge view MODEL --camera --pose
CommandJob SetupSimulate(CLI::App& sub);   // verge simulate [SCENE] --joints
CommandJob SetupJunctions(CLI::App& sub);  // verge junctions --image --model --camera --pose
CommandJob SetupMeasure(CLI::App& sub);    // verge measure
CommandJob SetupLocalize(CLI::App& sub);   // verge localize [SEQUENCE]
CommandJob SetupBench(CLI::App& sub);      // verge bench
CommandJob SetupCalibrate(CLI::App& sub);  // verge calibrate

}  // namespace verge::cli
