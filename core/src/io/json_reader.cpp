// Strict JSON reading with key paths in every error.
#include "io/json_reader.hpp"

#include <fstream>
#include <sstream>

namespace vtvl::io {

namespace {
std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}
}  // namespace

std::string Range::describe() const {
  std::string s;
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  if (has_lo && has_hi) return "in " + std::string(lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + (hi_open ? ")" : "]");
  if (has_lo) return std::string(lo_open ? "> " : ">= ") + fmt(lo);
  if (has_hi) return std::string(hi_open ? "< " : "<= ") + fmt(hi);
  return "finite";
}

bool Range::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

JsonReader::JsonReader(const json& j, std::string file, std::string path)
    : j_(j), file_(std::move(file)), path_(std::move(path)) {
  if (!j_.is_object()) throw InputError(file_, path_, "must be an object");
}

std::string JsonReader::key_path(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

void JsonReader::fail(const std::string& key, const std::string& message) const {
  throw InputError(file_, key.empty() ? path_ : key_path(key), message);
}

bool JsonReader::has(const std::string& key) const { return j_.contains(key); }

bool JsonReader::is_null(const std::string& key) const { return j_.contains(key) && j_.at(key).is_null(); }

void JsonReader::ignore(const std::string& key) { seen_.insert(key); }

const json& JsonReader::at(const std::string& key) {
  seen_.insert(key);
  auto it = j_.find(key);
  if (it == j_.end()) fail(key, "missing required key");
  return *it;
}

JsonReader JsonReader::object(const std::string& key) {
  const json& v = at(key);
  if (!v.is_object()) fail(key, "must be an object");
  return JsonReader(v, file_, key_path(key));
}

std::optional<JsonReader> JsonReader::optional_object(const std::string& key) {
  if (!has(key)) return std::nullopt;
  return object(key);
}

std::vector<JsonReader> JsonReader::object_array(const std::string& key, bool allow_empty) {
  const json& v = at(key);
  if (!v.is_array()) fail(key, "must be an array of objects");
  if (v.empty() && !allow_empty) fail(key, "must not be empty");
  std::vector<JsonReader> out;
  for (size_t i = 0; i < v.size(); ++i) {
    const std::string p = key_path(key) + "[" + std::to_string(i) + "]";
    if (!v[i].is_object()) throw InputError(file_, p, "must be an object");
    out.emplace_back(v[i], file_, p);
  }
  return out;
}

static bool json_number(const json& v, double& out) {
  if (!v.is_number()) return false;
  out = v.get<double>();
  return true;
}

double JsonReader::number(const std::string& key, Range r) {
  const json& v = at(key);
  double d = 0;
  if (!json_number(v, d)) fail(key, "must be a number, got " + v.dump());
  if (!std::isfinite(d)) fail(key, "must be finite");
  if (!r.contains(d)) fail(key, "must be " + r.describe() + ", got " + fmt(d));
  return d;
}

double JsonReader::number_or(const std::string& key, double fallback, Range r) {
  return has(key) ? number(key, r) : fallback;
}

int JsonReader::integer(const std::string& key, int lo, int hi) {
  const json& v = at(key);
  if (!v.is_number_integer() && !(v.is_number_float() && std::floor(v.get<double>()) == v.get<double>()))
    fail(key, "must be an integer, got " + v.dump());
  const double d = v.get<double>();
  if (d < lo || d > hi) fail(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + v.dump());
  return static_cast<int>(d);
}

bool JsonReader::boolean(const std::string& key) {
  const json& v = at(key);
  if (!v.is_boolean()) fail(key, "must be true or false, got " + v.dump());
  return v.get<bool>();
}

bool JsonReader::boolean_or(const std::string& key, bool fallback) { return has(key) ? boolean(key) : fallback; }

std::string JsonReader::string(const std::string& key) {
  const json& v = at(key);
  if (!v.is_string()) fail(key, "must be a string, got " + v.dump());
  return v.get<std::string>();
}

std::string JsonReader::string_or(const std::string& key, const std::string& fallback) {
  return has(key) ? string(key) : fallback;
}

std::string JsonReader::one_of(const std::string& key, const std::vector<std::string>& choices) {
  std::string s = string(key);
  for (const auto& c : choices)
    if (s == c) return s;
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + ("\"" + c + "\"");
  fail(key, "must be one of " + list + ", got \"" + s + "\"");
}

std::vector<double> JsonReader::numbers(const std::string& key, int size, Range r) {
  const json& v = at(key);
  if (!v.is_array()) fail(key, "must be an array of numbers");
  if (size >= 0 && static_cast<int>(v.size()) != size)
    fail(key, "must have " + std::to_string(size) + " elements, got " + std::to_string(v.size()));
  std::vector<double> out;
  for (size_t i = 0; i < v.size(); ++i) {
    const std::string p = key_path(key) + "[" + std::to_string(i) + "]";
    double d = 0;
    if (!json_number(v[i], d)) throw InputError(file_, p, "must be a number, got " + v[i].dump());
    if (!r.contains(d)) throw InputError(file_, p, "must be " + r.describe() + ", got " + fmt(d));
    out.push_back(d);
  }
  return out;
}

std::vector<int> JsonReader::integers(const std::string& key, int lo, int hi) {
  const json& v = at(key);
  if (!v.is_array() || v.empty()) fail(key, "must be a non-empty array of integers");
  std::vector<int> out;
  for (size_t i = 0; i < v.size(); ++i) {
    const std::string p = key_path(key) + "[" + std::to_string(i) + "]";
    if (!v[i].is_number_integer()) throw InputError(file_, p, "must be an integer, got " + v[i].dump());
    const auto x = v[i].get<long long>();
    if (x < lo || x > hi)
      throw InputError(file_, p, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out.push_back(static_cast<int>(x));
  }
  return out;
}

std::vector<std::string> JsonReader::strings(const std::string& key) {
  const json& v = at(key);
  if (!v.is_array()) fail(key, "must be an array of strings");
  std::vector<std::string> out;
  for (size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_string())
      throw InputError(file_, key_path(key) + "[" + std::to_string(i) + "]", "must be a string");
    out.push_back(v[i].get<std::string>());
  }
  return out;
}

Vec3 JsonReader::vec3(const std::string& key, Range r) {
  auto v = numbers(key, 3, r);
  return Vec3(v[0], v[1], v[2]);
}

Vec2 JsonReader::vec2(const std::string& key, Range r) {
  auto v = numbers(key, 2, r);
  return Vec2(v[0], v[1]);
}

Mat3 JsonReader::mat3(const std::string& key) {
  const json& v = at(key);
  if (!v.is_array() || v.size() != 3) fail(key, "must be a 3x3 array of numbers");
  Mat3 m;
  for (int i = 0; i < 3; ++i) {
    const std::string p = key_path(key) + "[" + std::to_string(i) + "]";
    if (!v[i].is_array() || v[i].size() != 3) throw InputError(file_, p, "must be an array of 3 numbers");
    for (int k = 0; k < 3; ++k) {
      double d = 0;
      if (!json_number(v[i][k], d) || !std::isfinite(d))
        throw InputError(file_, p + "[" + std::to_string(k) + "]", "must be a finite number");
      m(i, k) = d;
    }
  }
  return m;
}

std::vector<Vec3> JsonReader::vec3_list(const std::string& key, size_t min_size, size_t max_size) {
  const json& v = at(key);
  if (!v.is_array() || v.size() < min_size || v.size() > max_size)
    fail(key, "must be a list of " + std::to_string(min_size) + " to " + std::to_string(max_size) +
                  " vectors [x, y, z]");
  std::vector<Vec3> out;
  for (size_t i = 0; i < v.size(); ++i) {
    const std::string p = key_path(key) + "[" + std::to_string(i) + "]";
    if (!v[i].is_array() || v[i].size() != 3) throw InputError(file_, p, "must be an array of 3 numbers");
    Vec3 x;
    for (int k = 0; k < 3; ++k) {
      double d = 0;
      if (!json_number(v[i][k], d) || !std::isfinite(d))
        throw InputError(file_, p + "[" + std::to_string(k) + "]", "must be a finite number");
      x(k) = d;
    }
    out.push_back(x);
  }
  return out;
}

namespace {
// Free-text annotations allowed in every object (the schemas' pattern
// "^(notes?|.+_note|rule|.+_rule)$"): accepted and ignored.
bool is_annotation(const std::string& k) {
  auto ends = [&](const char* suf) {
    const size_t n = std::char_traits<char>::length(suf);
    return k.size() > n && k.compare(k.size() - n, n, suf) == 0;
  };
  return k == "note" || k == "notes" || k == "rule" || ends("_note") || ends("_rule");
}
}  // namespace

void JsonReader::finish() const {
  for (auto it = j_.begin(); it != j_.end(); ++it) {
    if (seen_.count(it.key())) continue;
    if (is_annotation(it.key()) && it.value().is_string()) continue;
    throw InputError(file_, key_path(it.key()), "unknown key");
  }
}

json parse_json_text(const std::string& text, const std::string& file_label) {
  try {
    // NaN/Infinity are not JSON; nlohmann refuses them as syntax errors.
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(file_label, "", std::string("not valid JSON: ") + e.what());
  }
}

std::string read_text_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, "", "cannot open file");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

void expect_schema(JsonReader& r, const std::string& expected) {
  const std::string s = r.string("schema");
  if (s != expected) r.fail("schema", "must be \"" + expected + "\", got \"" + s + "\"");
}

}  // namespace vtvl::io
