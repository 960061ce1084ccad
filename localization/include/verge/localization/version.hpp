#pragma once

namespace verge {
// "major.minor.patch" of this build of verge.
const char* VersionString();
}  // namespace verge
