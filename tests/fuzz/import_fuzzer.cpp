// libFuzzer harness: CAD import through the path users take, verge::cad::ImportMesh with
// isolated = true (assimp parses in a child process with an address-space and a wall-clock
// limit; the parent validates the mesh it gets back). The first input byte picks the file
// name's extension (content detection may override it), the rest is the file. References
// to other files resolve only inside the input's folder (the fuzzer's temporary directory):
// an input naming ../../etc/passwd is an error, never vertices.
// In-process assimp parsing is not fuzzed: Debian's assimp 5.2.5 is known to crash on
// malformed input in every reader verge uses, which is why the import is isolated.
// What runs in this process is verge's own code: DetectFormat's content sniffing, the reply
// protocol and the mesh validation.
//
// Child processes: a crash or an allocation over the child's limit inside assimp is the
// expected, handled case (ImportMesh throws verge::Error). libFuzzer's handlers are
// inherited across fork(), so such a child may still print a libFuzzer report and leave an
// "oom-"/"crash-" file before it exits; only this process's exit status counts (fuzz.sh).
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "fuzz_util.hpp"
#include "verge/cad/import.hpp"

extern "C" void __sanitizer_set_death_callback(void (*callback)(void));

namespace {

const char* const kExtensions[] = {"obj", "stl", "ply", "off", "gltf", "glb", "bin", "dae"};
constexpr size_t kNumExtensions = sizeof(kExtensions) / sizeof(kExtensions[0]);

// In the import child: a fatal signal kills it as it would without the fuzzer (no libFuzzer
// crash report, no artifact), and a sanitizer report ends it with _exit.
void InChild() {
  for (int sig : {SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGABRT}) signal(sig, SIG_DFL);
  __sanitizer_set_death_callback([] { _exit(99); });
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  pthread_atfork(nullptr, nullptr, InChild);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string name = std::string("model.") + kExtensions[data[0] % kNumExtensions];
  const std::string path = verge::fuzz::WriteInput(name, data + 1, size - 1);
  verge::fuzz::ExpectOnlyVergeErrors("DetectFormat", [&] { (void)verge::cad::DetectFormat(path); });
  verge::cad::ImportOptions options;
  options.isolated = true;
  options.max_memory_bytes = size_t{256} << 20;  // small, so that the limit is exercised
  options.timeout_s = 5.0;
  options.max_triangles = 1'000'000;
  verge::fuzz::ExpectOnlyVergeErrors("ImportMesh", [&] {
    const verge::cad::TriangleMesh mesh = verge::cad::ImportMesh(path, options);
    // What the parent accepted must be a valid mesh within the limits.
    if (mesh.num_triangles() > options.max_triangles) {
      std::fprintf(stderr, "ImportMesh returned %zu triangles, over max_triangles\n",
                   mesh.num_triangles());
      std::abort();
    }
    try {
      mesh.Validate("imported mesh");
    } catch (const verge::Error& e) {
      std::fprintf(stderr, "ImportMesh returned an invalid mesh: %s\n", e.what());
      std::abort();
    }
  });
  return 0;
}
