// Isolated assimp import. The parent forks; the child limits its address space
// (RLIMIT_AS), parses the file with assimp, flattens the node hierarchy into one triangle
// mesh and streams it back through a pipe:
//   "VRGM" | u32 status (0 ok, 1 error) |
//     ok:    u64 num_vertices | u64 num_triangles | 3 doubles per vertex | 3 i32 per triangle
//     error: u32 length | message bytes
// The parent waits at most timeout_s (SIGKILL after that), bounds what it accepts by
// max_triangles, and validates the mesh again.
#include "verge/cad/import.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <new>
#include <sstream>
#include <vector>

#include "verge/common/error.hpp"

namespace verge::cad {

LengthUnit ParseLengthUnit(const std::string& text) {
  if (text == "m") return LengthUnit::kMetre;
  if (text == "cm") return LengthUnit::kCentimetre;
  if (text == "mm") return LengthUnit::kMillimetre;
  throw Error("unit: expected m, cm or mm, got \"" + text + "\"");
}

double MetresPerUnit(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::kMetre:
      return 1.0;
    case LengthUnit::kCentimetre:
      return 0.01;
    case LengthUnit::kMillimetre:
      return 0.001;
  }
  return 1.0;
}

void ImportOptions::Validate() const {
  VERGE_THROW_IF(
      max_memory_bytes < (size_t{64} << 20),
      "ImportOptions.max_memory_bytes must be at least 64 MiB, got " << max_memory_bytes);
  VERGE_THROW_IF(!(timeout_s > 0) || !std::isfinite(timeout_s),
                 "ImportOptions.timeout_s must be positive, got " << timeout_s);
  VERGE_THROW_IF(max_triangles == 0 || max_triangles > (size_t{1} << 30),
                 "ImportOptions.max_triangles must be in [1, 2^30], got " << max_triangles);
}

namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return Lower(path.substr(dot + 1));
}

bool StartsWith(const std::string& s, const char* prefix) {
  return s.compare(0, std::strlen(prefix), prefix) == 0;
}

// Format from the first bytes of the file and its size; "" when not recognised.
std::string FormatFromContent(const std::string& head, uint64_t size) {
  if (head.size() >= 4 && head.compare(0, 4, "glTF") == 0) return "glb";
  // Binary STL: 80-byte header, u32 count, 50 bytes per triangle. Checked before "solid",
  // because binary exporters often start the header with "solid" too.
  if (head.size() >= 84) {
    uint32_t n = 0;
    std::memcpy(&n, head.data() + 80, 4);
    if (size == 84 + 50 * static_cast<uint64_t>(n)) return "stl";
  }
  // Skip a UTF-8 byte order mark and leading white space.
  size_t i = head.size() >= 3 && head.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
  while (i < head.size() && std::isspace(static_cast<unsigned char>(head[i]))) ++i;
  const std::string text = head.substr(i);
  if (StartsWith(text, "solid") &&
      (text.find("facet") != std::string::npos || text.find("endsolid") != std::string::npos))
    return "stl";
  if (StartsWith(text, "ply") && text.size() > 3 && (text[3] == '\n' || text[3] == '\r'))
    return "ply";
  // OFF and its variants: [ST][C][N][4][n]OFF on the first line.
  {
    const std::string first = text.substr(0, text.find_first_of("\r\n"));
    const size_t off = first.find("OFF");
    if (off != std::string::npos && off <= 5) {
      bool prefix_ok = true;
      for (size_t k = 0; k < off; ++k) prefix_ok &= std::strchr("STCN4n", first[k]) != nullptr;
      if (prefix_ok) return "off";
    }
  }
  if (StartsWith(text, "{") && text.find("\"asset\"") != std::string::npos) return "gltf";
  // OBJ: some "v x y z" line and some face line, in the head of the file.
  std::istringstream lines(text);
  std::string line;
  bool has_v = false, has_f = false;
  while (std::getline(lines, line)) {
    if (StartsWith(line, "v ") || StartsWith(line, "v\t")) has_v = true;
    if (StartsWith(line, "f ") || StartsWith(line, "f\t")) has_f = true;
  }
  if (has_v && (has_f || head.size() < size)) return "obj";
  return "";
}

// ---------------------------------------------------------------------------------------
// The part that runs assimp (in the child, or in-process).

// Error from the reader: the message, and whether it came from running out of memory.
struct ReadFailure {
  std::string message;
  bool out_of_memory = false;
};

void AddNode(const aiScene& scene, const aiNode& node, const aiMatrix4x4& parent, TriangleMesh* out,
             int depth) {
  if (depth > 256) throw ReadFailure{"node hierarchy deeper than 256 levels", false};
  const aiMatrix4x4 transform = parent * node.mTransformation;
  for (unsigned m = 0; m < node.mNumMeshes; ++m) {
    if (node.mMeshes[m] >= scene.mNumMeshes) {
      throw ReadFailure{"a node refers to a missing mesh", false};
    }
    const aiMesh& mesh = *scene.mMeshes[node.mMeshes[m]];
    const int offset = static_cast<int>(out->vertices.size());
    for (unsigned v = 0; v < mesh.mNumVertices; ++v) {
      const aiVector3D p = transform * mesh.mVertices[v];
      out->vertices.emplace_back(p.x, p.y, p.z);
    }
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      std::array<int, 3> tri;
      for (int k = 0; k < 3; ++k) {
        if (face.mIndices[k] >= mesh.mNumVertices) {
          throw ReadFailure{"a face refers to a missing vertex", false};
        }
        tri[k] = offset + static_cast<int>(face.mIndices[k]);
      }
      out->triangles.push_back(tri);
    }
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c) {
    AddNode(scene, *node.mChildren[c], transform, out, depth + 1);
  }
}

// Number of "f" statements in OBJ text.
size_t CountObjFaceStatements(const std::string& text) {
  size_t count = 0;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t i = pos;
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) ++i;
    if (i < text.size() && text[i] == 'f' &&
        (i + 1 == text.size() || std::isspace(static_cast<unsigned char>(text[i + 1])))) {
      ++count;
    }
    const size_t end = text.find('\n', pos);
    if (end == std::string::npos) break;
    pos = end + 1;
  }
  return count;
}

// Reads `path` with assimp, `format` as the hint when the extension does not say it.
TriangleMesh ReadWithAssimp(const std::string& path, const std::string& format) {
  Assimp::Importer importer;
  importer.SetPropertyBool(AI_CONFIG_PP_FD_REMOVE, true);  // drop degenerate triangles
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                  aiComponent_COLORS | aiComponent_TEXCOORDS |
                                  aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
                                  aiComponent_TEXTURES | aiComponent_LIGHTS | aiComponent_CAMERAS);
  const unsigned read_flags = aiProcess_ValidateDataStructure;
  const aiScene* scene = nullptr;
  std::string data;
  if (!format.empty() && format != Extension(path)) {
    // The name does not say the format: give assimp the bytes with the detected format.
    std::ifstream in(path, std::ios::binary);
    if (!in) throw ReadFailure{"cannot open the file", false};
    std::ostringstream buffer;
    buffer << in.rdbuf();
    data = buffer.str();
    scene = importer.ReadFileFromMemory(data.data(), data.size(), read_flags, format.c_str());
  } else {
    scene = importer.ReadFile(path, read_flags);
  }
  auto failure = [&importer](const std::string& what) {
    const std::string message = importer.GetErrorString();
    const bool oom = message.find("bad_alloc") != std::string::npos;
    return ReadFailure{what + (message.empty() ? "" : ": " + message), oom};
  };
  if (scene == nullptr) throw failure("assimp cannot read it");
  const unsigned meshes_before = scene->mNumMeshes;
  if (format == "obj" || (format.empty() && Extension(path) == "obj")) {
    // assimp's OBJ reader silently drops malformed face statements (an empty "f" line):
    // a partial model must not pass as whole.
    if (data.empty()) {
      std::ifstream in(path, std::ios::binary);
      std::ostringstream buffer;
      buffer << in.rdbuf();
      data = buffer.str();
    }
    const size_t statements = CountObjFaceStatements(data);
    size_t faces = 0;
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) faces += scene->mMeshes[m]->mNumFaces;
    if (faces < statements) {
      std::ostringstream s;
      s << "malformed OBJ: " << statements << " face statements but assimp read " << faces
        << " faces";
      throw ReadFailure{s.str(), false};
    }
  }
  scene = importer.ApplyPostProcessing(aiProcess_ValidateDataStructure | aiProcess_FindInvalidData |
                                       aiProcess_FindDegenerates | aiProcess_RemoveComponent |
                                       aiProcess_JoinIdenticalVertices | aiProcess_Triangulate);
  if (scene == nullptr) throw failure("assimp post-processing failed");
  if (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) {
    throw ReadFailure{"assimp marked the scene incomplete", false};
  }
  if (scene->mFlags & AI_SCENE_FLAGS_VALIDATION_WARNING) {
    throw ReadFailure{"assimp's validation found problems in the data", false};
  }
  if (scene->mNumMeshes == 0 || scene->mMeshes == nullptr) {
    throw ReadFailure{"the file contains no mesh", false};
  }
  if (scene->mNumMeshes < meshes_before) {
    std::ostringstream s;
    s << "post-processing removed " << meshes_before - scene->mNumMeshes << " of " << meshes_before
      << " meshes (invalid or degenerate data)";
    throw ReadFailure{s.str(), false};
  }
  if (scene->mRootNode == nullptr) throw ReadFailure{"the scene has no root node", false};
  TriangleMesh mesh;
  AddNode(*scene, *scene->mRootNode, aiMatrix4x4(), &mesh, 0);
  if (mesh.triangles.empty()) {
    throw ReadFailure{"the file contains no triangles (only points or lines)", false};
  }
  return mesh;
}

// ---------------------------------------------------------------------------------------
// Pipe protocol.

bool WriteAll(int fd, const void* data, size_t size) {
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = write(fd, p, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    size -= static_cast<size_t>(n);
  }
  return true;
}

constexpr char kMagic[4] = {'V', 'R', 'G', 'M'};

void WriteError(int fd, const std::string& message, uint32_t status) {
  WriteAll(fd, kMagic, 4);
  WriteAll(fd, &status, 4);
  const uint32_t n = static_cast<uint32_t>(std::min<size_t>(message.size(), 4096));
  WriteAll(fd, &n, 4);
  WriteAll(fd, message.data(), n);
}

[[noreturn]] void RunChild(int fd, const std::string& path, const std::string& format,
                           size_t max_memory_bytes) {
  signal(SIGPIPE, SIG_IGN);
#if !defined(__SANITIZE_ADDRESS__)
  // The limit counts what the child may add to the address space it inherited.
  size_t current = 0;
  {
    std::ifstream statm("/proc/self/statm");
    size_t pages = 0;
    if (statm >> pages) current = pages * static_cast<size_t>(sysconf(_SC_PAGESIZE));
  }
  rlimit limit{};
  limit.rlim_cur = limit.rlim_max = current + max_memory_bytes;
  setrlimit(RLIMIT_AS, &limit);
#endif
  rlimit no_core{};
  setrlimit(RLIMIT_CORE, &no_core);
  int code = 0;
  try {
    const TriangleMesh mesh = ReadWithAssimp(path, format);
    const uint32_t status = 0;
    const uint64_t nv = mesh.vertices.size(), nt = mesh.triangles.size();
    bool ok = WriteAll(fd, kMagic, 4) && WriteAll(fd, &status, 4) && WriteAll(fd, &nv, 8) &&
              WriteAll(fd, &nt, 8);
    // Vec3 is three packed doubles, std::array<int, 3> three packed ints.
    static_assert(sizeof(Vec3) == 24 && sizeof(std::array<int, 3>) == 12, "packed layout");
    ok = ok && WriteAll(fd, mesh.vertices.data(), nv * sizeof(Vec3)) &&
         WriteAll(fd, mesh.triangles.data(), nt * sizeof(std::array<int, 3>));
    code = ok ? 0 : 3;
  } catch (const ReadFailure& e) {
    WriteError(fd, e.message, e.out_of_memory ? 2 : 1);
  } catch (const std::bad_alloc&) {
    WriteError(fd, "", 2);
  } catch (const std::exception& e) {
    WriteError(fd, std::string("assimp cannot read it: ") + e.what(), 1);
  } catch (...) {
    WriteError(fd, "assimp cannot read it: unknown exception", 1);
  }
  close(fd);
  _exit(code);
}

std::string FormatBytes(size_t bytes) {
  std::ostringstream s;
  if (bytes % (size_t{1} << 30) == 0) {
    s << (bytes >> 30) << " GiB";
  } else {
    s << (bytes >> 20) << " MiB";
  }
  return s.str();
}

std::string FormatSeconds(double s) {
  std::ostringstream out;
  out << s << " s";
  return out.str();
}

TriangleMesh ImportIsolated(const std::string& path, const std::string& format,
                            const ImportOptions& options) {
  int fds[2];
  VERGE_THROW_IF(pipe2(fds, O_CLOEXEC) != 0, path << ": cannot create a pipe for the import");
  const pid_t pid = fork();
  if (pid < 0) {
    close(fds[0]);
    close(fds[1]);
    throw Error(path, "cannot fork the import process");
  }
  if (pid == 0) {
    close(fds[0]);
    RunChild(fds[1], path, format, options.max_memory_bytes);
  }
  close(fds[1]);
  const int fd = fds[0];
  // Largest reply we accept: header plus max_triangles triangles and 3x as many vertices.
  const uint64_t max_bytes = 32 + options.max_triangles * (12 + 3 * 24) + 8192;
  std::string reply;
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(options.timeout_s));
  bool timed_out = false, oversized = false;
  std::vector<char> chunk(1 << 16);
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          deadline - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fd, POLLIN, 0};
    const int r = poll(&p, 1, static_cast<int>(std::min<long long>(left, 1000)));
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) continue;
    const ssize_t n = read(fd, chunk.data(), chunk.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // EOF: the child closed its end (exited or crashed)
    reply.append(chunk.data(), static_cast<size_t>(n));
    if (reply.size() > max_bytes) {
      oversized = true;
      break;
    }
  }
  close(fd);
  if (timed_out || oversized) kill(pid, SIGKILL);
  int status = 0;
  // After EOF the child exits promptly; bound the wait anyway.
  for (int i = 0; i < 2000; ++i) {
    const pid_t w = waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) break;
    if (i == 1000) kill(pid, SIGKILL);
    usleep(1000);
  }
  if (timed_out) throw Error(path, "import timed out after " + FormatSeconds(options.timeout_s));
  if (oversized) {
    throw Error(path, "import sent more data than max_triangles = " +
                          std::to_string(options.max_triangles) + " allows");
  }
  const std::string memory_message =
      "import exceeded the memory limit of " + FormatBytes(options.max_memory_bytes);
  auto need = [&](size_t offset, size_t bytes) {
    if (reply.size() < offset + bytes) {
      if (WIFSIGNALED(status)) {
        const int sig = WTERMSIG(status);
        // An allocation past RLIMIT_AS that the reader did not check ends in SIGSEGV or
        // SIGABRT; we cannot tell that apart from other crashes, so say both.
        throw Error(path,
                    "import crashed (signal " + std::to_string(sig) + ", " + strsignal(sig) + ")");
      }
      throw Error(path, "import process ended without a complete reply");
    }
  };
  need(0, 8);
  if (reply.compare(0, 4, kMagic, 4) != 0) throw Error(path, "import process replied garbage");
  uint32_t code = 0;
  std::memcpy(&code, reply.data() + 4, 4);
  if (code != 0) {
    need(8, 4);
    uint32_t n = 0;
    std::memcpy(&n, reply.data() + 8, 4);
    need(12, n);
    const std::string message = reply.substr(12, n);
    if (code == 2) {
      throw Error(path, message.empty() ? memory_message : memory_message + " (" + message + ")");
    }
    throw Error(path, message);
  }
  need(8, 16);
  uint64_t nv = 0, nt = 0;
  std::memcpy(&nv, reply.data() + 8, 8);
  std::memcpy(&nt, reply.data() + 16, 8);
  VERGE_THROW_IF(
      nt > options.max_triangles,
      path << ": " << nt << " triangles, more than max_triangles = " << options.max_triangles);
  VERGE_THROW_IF(nv > 3 * nt, path << ": " << nv << " vertices for " << nt << " triangles");
  const size_t expected = 24 + nv * 24 + nt * 12;
  VERGE_THROW_IF(reply.size() != expected,
                 path << ": import reply has " << reply.size() << " bytes, expected " << expected);
  TriangleMesh mesh;
  mesh.vertices.resize(nv);
  mesh.triangles.resize(nt);
  std::memcpy(static_cast<void*>(mesh.vertices.data()), reply.data() + 24, nv * 24);
  std::memcpy(mesh.triangles.data(), reply.data() + 24 + nv * 24, nt * 12);
  return mesh;
}

}  // namespace

std::string DetectFormat(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Extension(path);
  in.seekg(0, std::ios::end);
  const uint64_t size = static_cast<uint64_t>(std::max<std::streamoff>(in.tellg(), 0));
  in.seekg(0);
  std::string head(static_cast<size_t>(std::min<uint64_t>(size, 4096)), '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  const std::string by_content = FormatFromContent(head, size);
  if (!by_content.empty()) return by_content;
  return Extension(path);
}

TriangleMesh ImportMesh(const std::string& path, const ImportOptions& options) {
  options.Validate();
  {
    std::error_code ec;
    VERGE_THROW_IF(!std::filesystem::is_regular_file(path, ec),
                   path << ": no such file (or not a regular file)");
    std::ifstream probe(path, std::ios::binary);
    VERGE_THROW_IF(!probe, path << ": cannot open the file");
  }
  const std::string format = DetectFormat(path);
  TriangleMesh mesh;
  if (options.isolated) {
    mesh = ImportIsolated(path, format, options);
  } else {
    try {
      mesh = ReadWithAssimp(path, format);
    } catch (const ReadFailure& e) {
      throw Error(path, e.message);
    } catch (const std::bad_alloc&) {
      throw Error(path, "import ran out of memory");
    }
    VERGE_THROW_IF(mesh.triangles.size() > options.max_triangles,
                   path << ": " << mesh.triangles.size()
                        << " triangles, more than max_triangles = " << options.max_triangles);
  }
  mesh.Validate(path);
  const double scale = MetresPerUnit(options.unit);
  if (scale != 1.0) {
    for (Vec3& v : mesh.vertices) v *= scale;
  }
  return mesh;
}

}  // namespace verge::cad
