// A strict reader over a JSON object: every get records the key, finish()
// refuses keys nobody asked for, and every error names file and key path.
#pragma once
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "vtvl/errors.hpp"
#include "vtvl/types.hpp"

namespace vtvl::io {

using json = nlohmann::json;

// Numeric range of a value; open or closed at each end.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;
  static Range positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Range non_negative() { return {0.0, std::numeric_limits<double>::infinity(), false, false}; }
  static Range unit() { return {0.0, 1.0, false, false}; }
  static Range any() { return {}; }
  static Range closed(double a, double b) { return {a, b, false, false}; }
  std::string describe() const;
  bool contains(double v) const;
};

class JsonReader {
 public:
  JsonReader(const json& j, std::string file, std::string path);

  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }
  std::string key_path(const std::string& key) const;
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

  bool has(const std::string& key) const;
  bool is_null(const std::string& key) const;
  void ignore(const std::string& key);  // free-text/free-form keys: accepted, unread

  JsonReader object(const std::string& key);
  std::optional<JsonReader> optional_object(const std::string& key);
  std::vector<JsonReader> object_array(const std::string& key, bool allow_empty = false);

  double number(const std::string& key, Range r = Range::any());
  double number_or(const std::string& key, double fallback, Range r = Range::any());
  int integer(const std::string& key, int lo, int hi);
  bool boolean(const std::string& key);
  bool boolean_or(const std::string& key, bool fallback);
  std::string string(const std::string& key);
  std::string string_or(const std::string& key, const std::string& fallback);
  std::string one_of(const std::string& key, const std::vector<std::string>& choices);
  std::vector<double> numbers(const std::string& key, int size, Range r = Range::any());  // size < 0: any length
  std::vector<int> integers(const std::string& key, int lo, int hi);
  std::vector<std::string> strings(const std::string& key);
  Vec3 vec3(const std::string& key, Range r = Range::any());
  Vec2 vec2(const std::string& key, Range r = Range::any());
  Mat3 mat3(const std::string& key);
  // A list of [x, y, z] vectors, min_size..max_size of them.
  std::vector<Vec3> vec3_list(const std::string& key, size_t min_size, size_t max_size);

  // Refuses every key not read or ignored.
  void finish() const;

 private:
  const json& at(const std::string& key);
  const json& j_;
  std::string file_;
  std::string path_;
  std::set<std::string> seen_;
};

// Parses text into JSON; syntax errors become InputError with line/column.
json parse_json_text(const std::string& text, const std::string& file_label);
// Reads a file; a missing file is an InputError naming it.
std::string read_text_file(const std::string& path);
// Checks the `schema` key equals `expected` ("vtvl.vehicle/1").
void expect_schema(JsonReader& r, const std::string& expected);

}  // namespace vtvl::io
