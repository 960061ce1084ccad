#include "verge/localization/measurer.hpp"

namespace verge::localization {

const char* MeasureStatusName(MeasureStatus status) {
  switch (status) {
    case MeasureStatus::kOk:
      return "OK";
    case MeasureStatus::kNotFound:
      return "NOT_FOUND";
    case MeasureStatus::kJointLimit:
      return "JOINT_LIMIT";
    case MeasureStatus::kNotConverged:
      return "NOT_CONVERGED";
    case MeasureStatus::kHeadFault:
      return "HEAD_FAULT";
    case MeasureStatus::kNotSeen:
      return "NOT_SEEN";
  }
  return "?";
}

const char* LookStatusName(LookStatus status) {
  switch (status) {
    case LookStatus::kOutOfView:
      return "OUT_OF_VIEW";
    case LookStatus::kSeen:
      return "SEEN";
    case LookStatus::kNotSeen:
      return "NOT_SEEN";
  }
  return "?";
}

}  // namespace verge::localization
