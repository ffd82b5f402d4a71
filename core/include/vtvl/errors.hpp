// Error types of the core. InputError names the file and key path of bad input.
#pragma once
#include <stdexcept>
#include <string>

namespace vtvl {

// Bad input: a malformed file, an unknown or missing key, a value out of range.
// what() reads "FILE: key.path[2].name: message".
class InputError : public std::runtime_error {
 public:
  InputError(const std::string& file, const std::string& key_path, const std::string& message)
      : std::runtime_error(compose(file, key_path, message)), file_(file), key_path_(key_path) {}
  const std::string& file() const { return file_; }
  const std::string& key_path() const { return key_path_; }

 private:
  static std::string compose(const std::string& file, const std::string& key, const std::string& msg) {
    std::string s = file.empty() ? std::string("<input>") : file;
    s += ": ";
    if (!key.empty()) s += key + ": ";
    return s + msg;
  }
  std::string file_;
  std::string key_path_;
};

}  // namespace vtvl
