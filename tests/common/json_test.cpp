#include "verge/common/json.hpp"

#include "support/test_support.hpp"
#include "verge/common/error.hpp"

namespace verge {
namespace {

using testing::HasSubstr;

std::string ErrorOf(const std::string& text) {
  try {
    ParseJson(text, "scene.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Json, ParsesValid) {
  const Json j = ParseJson(R"({"a": 1, "b": {"c": [1, 2]}})", "x.json");
  EXPECT_EQ(j["b"]["c"][1].get<int>(), 2);
}

TEST(Json, RejectsDuplicateKeyNamingPath) {
  const std::string e = ErrorOf(R"({"head": {"baseline_m": 0.18, "baseline_m": 0.2}})");
  EXPECT_THAT(e, HasSubstr("scene.json"));
  EXPECT_THAT(e, HasSubstr("duplicate key at /head/baseline_m"));
}

TEST(Json, RejectsDeepNesting) {
  std::string deep(100, '[');
  deep += std::string(100, ']');
  EXPECT_THAT(ErrorOf(deep), HasSubstr("nesting deeper"));
}

TEST(Json, RejectsOversize) {
  JsonLimits limits;
  limits.max_bytes = 10;
  EXPECT_THROW(ParseJson(R"({"aaaaaaaaaaaa": 1})", "x", limits), Error);
}

TEST(Json, SyntaxErrorHasPosition) { EXPECT_THAT(ErrorOf("{\"a\": }"), HasSubstr("parse error")); }

TEST(Json, ReaderNamesFieldOnError) {
  const Json j = ParseJson(R"({"head": {"baseline_m": "wide"}})", "scene.json");
  const JsonReader r(j, "scene.json");
  try {
    r.Object("head").Number("baseline_m");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("scene.json: /head/baseline_m: must be a number"));
  }
  EXPECT_THROW(r.Object("head").RejectUnknownKeys({"tilt"}), Error);
}

TEST(Json, ReaderPoses) {
  const Json j = ParseJson(
      R"({"p": {"xyz": [1, 2, 3], "rpy_deg": [0, 0, 90]}, "q": "1,2,3,0,0,90"})", "x.json");
  const JsonReader r(j, "x.json");
  EXPECT_THAT(r.Pose("p"), test::IsNearPose(r.Pose("q"), std::make_pair(1e-12, 1e-12)));
}

}  // namespace
}  // namespace verge
