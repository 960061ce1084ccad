#include "verge/common/error.hpp"

#include <cstdio>
#include <cstdlib>

namespace verge::internal {

void CheckFailed(const char* file, int line, const char* condition, const std::string& message) {
  std::fprintf(stderr, "verge: internal check failed at %s:%d: %s %s\n", file, line, condition,
               message.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace verge::internal
