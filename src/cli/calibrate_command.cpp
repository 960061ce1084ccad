// verge calibrate: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupCalibrate(CLI::App& sub) {
  return []() -> int { throw Error("verge calibrate: not implemented yet"); };
}

}  // namespace verge::cli
