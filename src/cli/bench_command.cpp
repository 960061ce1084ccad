// verge bench: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupBench(CLI::App& sub) {
  return []() -> int { throw Error("verge bench: not implemented yet"); };
}

}  // namespace verge::cli
