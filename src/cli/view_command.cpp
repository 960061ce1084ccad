// verge view: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupView(CLI::App& sub) {
  return []() -> int { throw Error("verge view: not implemented yet"); };
}

}  // namespace verge::cli
