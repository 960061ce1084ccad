// verge simulate: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupSimulate(CLI::App& sub) {
  return []() -> int { throw Error("verge simulate: not implemented yet"); };
}

}  // namespace verge::cli
