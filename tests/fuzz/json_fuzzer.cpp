// libFuzzer harness: verge::ParseJson (size and nesting limits, duplicate keys) and the
// typed JsonReader accessors on whatever parses. Every failure must be verge::Error.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "verge/common/json.hpp"

namespace {

// Calls each typed accessor on every key of an object, one level deep, as the scene and
// sequence loaders do.
void ExerciseReader(const verge::Json& json) {
  if (!json.is_object()) return;
  const verge::JsonReader reader(json, "fuzz.json");
  for (auto it = json.begin(); it != json.end(); ++it) {
    const std::string& key = it.key();
    using verge::fuzz::ExpectOnlyVergeErrors;
    ExpectOnlyVergeErrors("Number", [&] { (void)reader.Number(key); });
    ExpectOnlyVergeErrors("Integer", [&] { (void)reader.Integer(key); });
    ExpectOnlyVergeErrors("Bool", [&] { (void)reader.Bool(key, false); });
    ExpectOnlyVergeErrors("String", [&] { (void)reader.String(key); });
    ExpectOnlyVergeErrors("Numbers", [&] { (void)reader.Numbers(key); });
    ExpectOnlyVergeErrors("Numbers3", [&] { (void)reader.Numbers(key, 3); });
    ExpectOnlyVergeErrors("Vector3", [&] { (void)reader.Vector3(key); });
    ExpectOnlyVergeErrors("Pose", [&] { (void)reader.Pose(key); });
    ExpectOnlyVergeErrors("Array", [&] { (void)reader.Array(key); });
    ExpectOnlyVergeErrors("Object", [&] {
      const verge::JsonReader child = reader.Object(key);
      child.RejectUnknownKeys({"xyz", "rpy_deg"});
    });
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  // Small limits so that the fuzzer reaches them: 64 KiB, depth 8 (the defaults are
  // 16 MiB and 32, which the same code enforces).
  verge::JsonLimits limits;
  limits.max_bytes = 64 << 10;
  limits.max_depth = 8;
  verge::fuzz::ExpectOnlyVergeErrors("ParseJson", [&] {
    const verge::Json json = verge::ParseJson(text, "fuzz.json", limits);
    ExerciseReader(json);
  });
  verge::fuzz::ExpectOnlyVergeErrors("ParseJson(default limits)",
                                     [&] { (void)verge::ParseJson(text, "fuzz.json"); });
  return 0;
}
