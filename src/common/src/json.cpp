#include "verge/common/json.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "verge/common/error.hpp"
#include "verge/common/units.hpp"

namespace verge {

namespace {

struct Frame {
  bool is_object = false;
  std::string key;  // key of this container in its parent ("" for root or array element)
  std::set<std::string> keys;
};

std::string PathOf(const std::vector<Frame>& stack, const std::string& leaf) {
  std::string p;
  for (size_t i = 1; i < stack.size(); ++i) p += "/" + stack[i].key;
  if (!leaf.empty()) p += "/" + leaf;
  return p.empty() ? "/" : p;
}

}  // namespace

Json ParseJson(const std::string& text, const std::string& source, const JsonLimits& limits) {
  VERGE_THROW_IF(text.size() > limits.max_bytes, source << ": " << text.size()
                                                        << " bytes is over the limit of "
                                                        << limits.max_bytes << " bytes");
  std::vector<Frame> stack;
  std::string pending_key;
  std::string error;
  auto callback = [&](int depth, Json::parse_event_t event, Json& parsed) -> bool {
    if (!error.empty()) return false;
    switch (event) {
      case Json::parse_event_t::object_start:
      case Json::parse_event_t::array_start:
        if (depth >= limits.max_depth) {
          error = "nesting deeper than " + std::to_string(limits.max_depth) + " levels at " +
                  PathOf(stack, pending_key);
          return false;
        }
        stack.push_back({event == Json::parse_event_t::object_start, pending_key, {}});
        pending_key.clear();
        break;
      case Json::parse_event_t::key: {
        const std::string key = parsed.get<std::string>();
        if (!stack.empty() && !stack.back().keys.insert(key).second) {
          error = "duplicate key at " + PathOf(stack, key);
          return false;
        }
        pending_key = key;
        break;
      }
      case Json::parse_event_t::object_end:
      case Json::parse_event_t::array_end:
        if (!stack.empty()) stack.pop_back();
        pending_key.clear();
        break;
      case Json::parse_event_t::value:
        if (!stack.empty() && stack.back().is_object) pending_key.clear();
        break;
    }
    return true;
  };
  Json result;
  try {
    result = Json::parse(text, callback, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const Json::parse_error& e) {
    if (!error.empty()) throw Error(source, error);
    std::string what = e.what();
    const auto pos = what.find("parse error");
    throw Error(source, "invalid JSON: " + (pos == std::string::npos ? what : what.substr(pos)));
  } catch (const Json::exception& e) {
    // e.g. out_of_range.406: a number too large for a double.
    if (!error.empty()) throw Error(source, error);
    throw Error(source, std::string("invalid JSON: ") + e.what());
  }
  if (!error.empty()) throw Error(source, error);
  return result;
}

Json ReadJsonFile(const std::string& path, const JsonLimits& limits) {
  std::error_code ec;
  VERGE_THROW_IF(!std::filesystem::is_regular_file(path, ec), path << ": no such file");
  const auto size = std::filesystem::file_size(path, ec);
  VERGE_THROW_IF(!ec && size > limits.max_bytes, path << ": " << size
                                                      << " bytes is over the limit of "
                                                      << limits.max_bytes << " bytes");
  std::ifstream in(path, std::ios::binary);
  VERGE_THROW_IF(!in, path << ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParseJson(ss.str(), path, limits);
}

void WriteJsonFile(const std::string& path, const Json& json) {
  std::ofstream out(path);
  VERGE_THROW_IF(!out, path << ": cannot write");
  out << json.dump(2) << "\n";
  VERGE_THROW_IF(!out, path << ": write failed");
}

JsonReader::JsonReader(const Json& object, std::string source, std::string path)
    : object_(object), source_(std::move(source)), path_(std::move(path)) {
  if (!object_.is_object()) {
    throw Error(source_, (path_.empty() ? std::string("/") : path_) + " must be a JSON object");
  }
}

void JsonReader::Fail(const std::string& key, const std::string& reason) const {
  throw Error(source_, PathOf(key) + ": " + reason);
}

bool JsonReader::Has(const std::string& key) const { return object_.contains(key); }

const Json& JsonReader::At(const std::string& key) const {
  auto it = object_.find(key);
  if (it == object_.end()) Fail(key, "missing field");
  return *it;
}

double JsonReader::Number(const std::string& key) const {
  const Json& v = At(key);
  if (!v.is_number()) Fail(key, "must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(key, "must be finite");
  return d;
}
double JsonReader::Number(const std::string& key, double fallback) const {
  return Has(key) ? Number(key) : fallback;
}
int JsonReader::Integer(const std::string& key) const {
  const Json& v = At(key);
  if (!v.is_number_integer()) Fail(key, "must be an integer");
  const auto i = v.get<long long>();
  if (i < -2147483647LL || i > 2147483647LL) Fail(key, "integer out of range");
  return static_cast<int>(i);
}
int JsonReader::Integer(const std::string& key, int fallback) const {
  return Has(key) ? Integer(key) : fallback;
}
bool JsonReader::Bool(const std::string& key, bool fallback) const {
  if (!Has(key)) return fallback;
  const Json& v = At(key);
  if (!v.is_boolean()) Fail(key, "must be true or false");
  return v.get<bool>();
}
std::string JsonReader::String(const std::string& key) const {
  const Json& v = At(key);
  if (!v.is_string()) Fail(key, "must be a string");
  return v.get<std::string>();
}
std::string JsonReader::String(const std::string& key, const std::string& fallback) const {
  return Has(key) ? String(key) : fallback;
}
std::vector<double> JsonReader::Numbers(const std::string& key, size_t expected_size) const {
  const Json& v = At(key);
  if (!v.is_array()) Fail(key, "must be an array of numbers");
  if (expected_size && v.size() != expected_size) {
    Fail(key, "must have " + std::to_string(expected_size) + " numbers, has " +
                  std::to_string(v.size()));
  }
  std::vector<double> out;
  for (const Json& x : v) {
    if (!x.is_number()) Fail(key, "must be an array of numbers");
    const double d = x.get<double>();
    if (!std::isfinite(d)) Fail(key, "must contain finite numbers");
    out.push_back(d);
  }
  return out;
}
Vec3 JsonReader::Vector3(const std::string& key) const {
  const auto v = Numbers(key, 3);
  return {v[0], v[1], v[2]};
}
Vec3 JsonReader::Vector3(const std::string& key, const Vec3& fallback) const {
  return Has(key) ? Vector3(key) : fallback;
}
Pose3 JsonReader::Pose(const std::string& key) const {
  const Json& v = At(key);
  if (v.is_string()) {
    try {
      return ParsePose(v.get<std::string>(), source_ + ": " + PathOf(key));
    } catch (const Error& e) {
      throw;
    }
  }
  if (!v.is_object()) Fail(key, "must be a pose {\"xyz\": [...], \"rpy_deg\": [...]} or a string");
  const JsonReader r = Object(key);
  r.RejectUnknownKeys({"xyz", "rpy_deg"});
  const Vec3 xyz = r.Vector3("xyz");
  const Vec3 rpy = r.Vector3("rpy_deg", Vec3::Zero());
  return PoseFromXyzRpy(xyz, {DegToRad(rpy.x()), DegToRad(rpy.y()), DegToRad(rpy.z())});
}
Pose3 JsonReader::Pose(const std::string& key, const Pose3& fallback) const {
  return Has(key) ? Pose(key) : fallback;
}
JsonReader JsonReader::Object(const std::string& key) const {
  const Json& v = At(key);
  if (!v.is_object()) Fail(key, "must be an object");
  return JsonReader(v, source_, PathOf(key));
}
const Json& JsonReader::Array(const std::string& key) const {
  const Json& v = At(key);
  if (!v.is_array()) Fail(key, "must be an array");
  return v;
}
void JsonReader::RejectUnknownKeys(const std::vector<std::string>& known) const {
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    bool ok = false;
    for (const auto& k : known) ok = ok || k == it.key();
    if (!ok) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      Fail(it.key(), "unknown field (known: " + list + ")");
    }
  }
}

Json PoseToJson(const Pose3& pose) {
  const Vec6 v = XyzRpyFromPose(pose);
  return Json{{"xyz", {v[0], v[1], v[2]}},
              {"rpy_deg", {RadToDeg(v[3]), RadToDeg(v[4]), RadToDeg(v[5])}}};
}

std::string ResolveRelativePath(const std::string& path, const std::string& relative_to) {
  const std::filesystem::path p(path);
  if (p.is_absolute() || relative_to.empty()) return path;
  return (std::filesystem::path(relative_to).parent_path() / p).lexically_normal().string();
}

}  // namespace verge
