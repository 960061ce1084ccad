// sensor_msgs/Image <-> verge::Image (8-bit grey). Internal to verge::ros.
#pragma once

#include <sensor_msgs/Image.h>

#include <string>

#include "verge/common/image.hpp"

namespace verge::ros {

// mono8, bgr8, rgb8, bgra8, rgba8 -> 8-bit grey (ITU-R BT.601 weights). False with `why`
// on another encoding or a malformed message (step or data too short).
bool ImageToGrey(const sensor_msgs::Image& msg, Image* grey, std::string* why);
// An 8-bit grey (or BGR) verge::Image as mono8 (bgr8).
void GreyToImage(const Image& image, sensor_msgs::Image* msg);

}  // namespace verge::ros
