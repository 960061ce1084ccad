// CAD import through assimp, isolated: the file is parsed in a child process with an
// address-space limit and a wall-clock limit, and only a plain triangle mesh comes back,
// which the parent validates again. A file assimp cannot read, or that would crash, hang
// or exhaust memory, is a verge::Error naming the file and the reason.
#pragma once

#include <cstddef>
#include <string>

#include "verge/cad/mesh.hpp"

namespace verge::cad {

enum class LengthUnit { kMetre, kCentimetre, kMillimetre };
// "m", "cm" or "mm"; throws verge::Error otherwise.
LengthUnit ParseLengthUnit(const std::string& text);
double MetresPerUnit(LengthUnit unit);

struct ImportOptions {
  LengthUnit unit = LengthUnit::kMetre;  // unit of the file's coordinates
  bool isolated = true;                  // parse in a child process (false: in-process)
  // Address space the child may add to what it inherits from the parent (RLIMIT_AS of the
  // child = its size at fork + this).
  size_t max_memory_bytes = size_t{2} << 30;
  double timeout_s = 60.0;  // wall-clock limit of the child
  size_t max_triangles = 20'000'000;
  void Validate() const;
};

// Formats recognised by content as well as by file name.
std::string DetectFormat(
    const std::string& path);  // "obj", "stl", "ply", "off", "gltf", "glb", ... or ""

// Throws verge::Error("<path>: <reason>") on any failure. With options.isolated the call
// forks (glibc's allocator is fork-safe; the child only runs assimp and writes to a pipe)
// and waits for the child; several threads may import at once.
TriangleMesh ImportMesh(const std::string& path, const ImportOptions& options = {});

}  // namespace verge::cad
