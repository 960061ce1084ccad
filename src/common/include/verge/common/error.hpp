// Error channels (after Ceres and COLMAP logging):
//  * VERGE_CHECK(cond): a broken invariant inside the library. Aborts with file:line.
//  * verge::Error / VERGE_THROW_IF: bad input or configuration at a boundary (a file that
//    cannot be read, an option out of range). The message names the file or option and
//    says what is wrong.
//  * Expected failures (a junction not found, a loop that does not converge) are never
//    thrown: they are statuses in the Summary of the algorithm that met them.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace verge {

// Bad input or configuration. what() is a complete, human-readable sentence.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  // "<file>: <reason>", the form every file-reading function uses.
  Error(const std::string& file, const std::string& reason)
      : std::runtime_error(file + ": " + reason) {}
};

namespace internal {
[[noreturn]] void CheckFailed(const char* file, int line, const char* condition,
                              const std::string& message);
}  // namespace internal

}  // namespace verge

#define VERGE_CHECK(cond)                                                       \
  do {                                                                          \
    if (!(cond)) ::verge::internal::CheckFailed(__FILE__, __LINE__, #cond, ""); \
  } while (false)

#define VERGE_CHECK_MSG(cond, msg)                                                      \
  do {                                                                                  \
    if (!(cond)) {                                                                      \
      std::ostringstream verge_check_os_;                                               \
      verge_check_os_ << msg;                                                           \
      ::verge::internal::CheckFailed(__FILE__, __LINE__, #cond, verge_check_os_.str()); \
    }                                                                                   \
  } while (false)

// Throws verge::Error(message) when cond holds. msg may use operator<<.
#define VERGE_THROW_IF(cond, msg)                  \
  do {                                             \
    if (cond) {                                    \
      std::ostringstream verge_throw_os_;          \
      verge_throw_os_ << msg;                      \
      throw ::verge::Error(verge_throw_os_.str()); \
    }                                              \
  } while (false)
