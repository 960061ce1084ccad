// verge measure: PLACEHOLDER until its issue lands (the owner replaces this file).
#include "commands.hpp"
#include "verge/common/error.hpp"

namespace verge::cli {

CommandJob SetupMeasure(CLI::App& sub) {
  return []() -> int { throw Error("verge measure: not implemented yet"); };
}

}  // namespace verge::cli
