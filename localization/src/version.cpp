#include "verge/localization/version.hpp"

namespace verge {
const char* VersionString() { return "0.1.0"; }
}  // namespace verge
