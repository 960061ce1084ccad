#include "verge/measurement/head_driver.hpp"

#include "verge/common/units.hpp"

namespace verge::measurement {

HeadSpec HeadSpec::EuroHead() {
  HeadSpec s;
  s.resolution_rad << DegToRad(0.007), DegToRad(0.007), DegToRad(0.03), DegToRad(0.03);
  s.max_rad << DegToRad(45), DegToRad(60), DegToRad(45), DegToRad(45);
  s.min_rad = -s.max_rad;
  s.max_velocity << DegToRad(73), DegToRad(73), DegToRad(330), DegToRad(330);
  s.max_acceleration << DegToRad(1600), DegToRad(2100), DegToRad(5100), DegToRad(5100);
  return s;
}

const char* HeadStatusName(HeadStatus status) {
  switch (status) {
    case HeadStatus::kOk:
      return "OK";
    case HeadStatus::kJointLimit:
      return "JOINT_LIMIT";
    case HeadStatus::kTimeout:
      return "TIMEOUT";
    case HeadStatus::kNoFrame:
      return "NO_FRAME";
    case HeadStatus::kFault:
      return "FAULT";
  }
  return "?";
}

}  // namespace verge::measurement
