// Shared by the libFuzzer harnesses (docs/reliability.md). The contract every harness
// checks: a loader given arbitrary bytes either returns or throws verge::Error; any other
// exception, a crash, a sanitizer report, a hang (-timeout) or an allocation over
// -rss_limit_mb is a finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "verge/common/error.hpp"

namespace verge::fuzz {

// A per-process scratch directory (removed at exit) for the loaders that take a path.
class Scratch {
 public:
  Scratch() {
    const char* base = std::getenv("TMPDIR");
    dir_ = std::string(base ? base : "/tmp") + "/verge-fuzz-" + std::to_string(getpid());
    std::filesystem::create_directories(dir_);
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
};

inline const std::string& ScratchDir() {
  static const Scratch scratch;
  return scratch.dir();
}

// Writes the fuzz input to ScratchDir()/name and returns the path.
inline std::string WriteInput(const std::string& name, const std::uint8_t* data, size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz harness: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

// Runs `load`; verge::Error is the expected way to refuse input, anything else aborts
// (libFuzzer then saves the input as a crash).
template <typename F>
void ExpectOnlyVergeErrors(const char* what, F&& load) {
  try {
    load();
  } catch (const verge::Error&) {
    // Refused with a clear message: the contract.
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: exception other than verge::Error: %s\n", what, e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "%s: non-standard exception\n", what);
    std::abort();
  }
}

}  // namespace verge::fuzz
