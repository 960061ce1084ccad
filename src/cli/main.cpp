// verge: localise a legged robot from a CAD model with a verging stereo head.
// Exit codes: 0 success, 1 failed job or bad input, 2 bad usage.
#include <cstdio>
#include <exception>
#include <map>
#include <string>

#include "commands.hpp"
#include "verge/common/error.hpp"
#include "verge/localization/version.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "verge: localise a legged robot from a CAD model with an active stereo head "
      "that verges on CAD junctions (Euro-Head method)."};
  app.set_version_flag("--version", verge::VersionString());
  app.require_subcommand(1);
  struct Entry {
    const char* name;
    const char* description;
    verge::cli::CommandJob (*setup)(CLI::App&);
  };
  const Entry entries[] = {
      {"inspect", "Counts, bounding box, feature lines and junctions of a CAD model",
       verge::cli::SetupInspect},
      {"mockup", "Generate the parametric double-hull cell mockup as an OBJ file",
       verge::cli::SetupMockup},
      {"view", "Junctions and lines a camera at a pose should see, with a wireframe picture",
       verge::cli::SetupView},
      {"simulate", "Render the stereo pair of the simulated head at given joint angles",
       verge::cli::SetupSimulate},
      {"junctions", "Detect the predicted CAD junctions in a real or rendered image",
       verge::cli::SetupJunctions},
      {"measure", "Measure single junctions by verging and photogrammetry; table and plots",
       verge::cli::SetupMeasure},
      {"localize", "Localise the robot along a walk (the bundled mockup walk by default)",
       verge::cli::SetupLocalize},
      {"bench", "Monte Carlo benchmark of pose error against ground truth", verge::cli::SetupBench},
      {"calibrate", "Head and camera calibration on the simulated head",
       verge::cli::SetupCalibrate},
  };
  std::map<std::string, verge::cli::CommandJob> jobs;
  for (const Entry& e : entries) {
    CLI::App* sub = app.add_subcommand(e.name, e.description);
    jobs[e.name] = e.setup(*sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  for (CLI::App* sub : app.get_subcommands()) {
    const std::string name = sub->get_name();
    try {
      return jobs.at(name)();
    } catch (const verge::Error& e) {
      std::fprintf(stderr, "verge %s: error: %s\n", name.c_str(), e.what());
      return 1;
    } catch (const std::bad_alloc&) {
      std::fprintf(stderr, "verge %s: error: out of memory\n", name.c_str());
      return 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "verge %s: internal error: %s\n", name.c_str(), e.what());
      return 1;
    }
  }
  return 2;
}
