// verge inspect: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupInspect(CLI::App& sub) {
  return []() -> int { throw Error("verge inspect: not implemented yet"); };
}

}  // namespace verge::cli
