// verge mockup: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupMockup(CLI::App& sub) {
  return []() -> int { throw Error("verge mockup: not implemented yet"); };
}

}  // namespace verge::cli
