#include "verge/localization/method.hpp"

#include "verge/common/error.hpp"

namespace verge::localization {

const char* MethodName(Method method) {
  switch (method) {
    case Method::kVerging:
      return "verging";
    case Method::kPhotogrammetry:
      return "photogrammetry";
  }
  return "?";
}

Method ParseMethod(const std::string& name) {
  if (name == MethodName(Method::kVerging)) return Method::kVerging;
  if (name == MethodName(Method::kPhotogrammetry)) return Method::kPhotogrammetry;
  throw Error("unknown method '" + name + "' (verging, photogrammetry)");
}

}  // namespace verge::localization
