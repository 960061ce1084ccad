// verge junctions: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupJunctions(CLI::App& sub) {
  return []() -> int { throw Error("verge junctions: not implemented yet"); };
}

}  // namespace verge::cli
