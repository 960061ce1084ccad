// The measurement methods a localiser can use (paper section IV compares them):
//  * kVerging: the closed verging loop (measurement/verging.hpp): pan, tilt and vergence
//    driven until the junction sits at the centre of both images;
//  * kPhotogrammetry: the baseline: cameras held parallel, one stereo pair per junction.
// The libraries pass the enum; its name (MethodName) is what the command line, the sequence
// and bench files, the bench's CSV and JSON and the ROS parameter `~method` spell.
#pragma once

#include <string>

namespace verge::localization {

enum class Method { kVerging, kPhotogrammetry };

// "verging" or "photogrammetry".
const char* MethodName(Method method);
// The method named `name` ("verging" or "photogrammetry"). Throws verge::Error naming the bad
// value and the allowed ones.
Method ParseMethod(const std::string& name);

}  // namespace verge::localization
