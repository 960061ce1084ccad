// verge localize: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupLocalize(CLI::App& sub) {
  return []() -> int { throw Error("verge localize: not implemented yet"); };
}

}  // namespace verge::cli
