// libFuzzer harness: verge::localization::LoadSequence (walk files) on arbitrary bytes
// written to a temporary sequence.json. Every failure must be verge::Error. The scene a
// sequence names is not loaded here (scene_fuzzer does that).
#include <cstdint>

#include "fuzz_util.hpp"
#include "verge/localization/sequence.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  const std::string path = verge::fuzz::WriteInput("sequence.json", data, size);
  verge::fuzz::ExpectOnlyVergeErrors("LoadSequence",
                                     [&] { (void)verge::localization::LoadSequence(path); });
  return 0;
}
