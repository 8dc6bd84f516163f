#pragma once
// A TOML configuration file read key by key, with the errors a person can act on: every problem names the
// file, line and column, the key, what was expected and what was found; keys nobody asked for are
// reported as unknown (a misspelt key must not silently fall back to its default). Getters never fail:
// they record the problem and return the fallback, and finish() reports everything at once.

#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/epson_pose.hpp"
#include "core/error.hpp"

namespace handeye {

class ConfigFile {
 public:
  // A missing or unparsable file is an error naming it (and the line of a syntax error).
  static Result<ConfigFile> load(const std::filesystem::path& path);
  static Result<ConfigFile> parse(std::string_view text, std::string source);
  ConfigFile(ConfigFile&&) noexcept;
  ConfigFile& operator=(ConfigFile&&) noexcept;
  ~ConfigFile();

  // Dotted keys ("robot.port"). Absent keys give the fallback; numbers must be finite (TOML's nan and inf
  // are errors) and are checked against [min, max].
  bool has(std::string_view key) const;
  double number(std::string_view key, double fallback, double min, double max);
  int integer(std::string_view key, int fallback, int min, int max);
  bool boolean(std::string_view key, bool fallback);
  std::string string(std::string_view key, std::string fallback);
  // One of `choices`; the error lists them.
  std::string choice(std::string_view key, std::string fallback, const std::vector<std::string>& choices);
  // A duration written in seconds ("keepalive_s = 20"), checked against [0, max_s].
  std::chrono::milliseconds seconds(std::string_view key, std::chrono::milliseconds fallback, double max_s);
  // A line terminator by name: "crlf", "cr" or "lf"; returns its bytes (terminator_name() is the inverse).
  std::string terminator(std::string_view key, std::string_view fallback);
  // An array of `count` finite numbers; `what` says what they are in the error. Nothing when absent or
  // wrong.
  std::optional<std::vector<double>> numbers(std::string_view key, size_t count, std::string_view what);
  // An array of strings; `what` says what they are in the error. Nothing when absent or wrong.
  std::optional<std::vector<std::string>> strings(std::string_view key, std::string_view what);
  // An array of six numbers: an Epson pose X, Y, Z, U, V, W (mm, deg).
  std::optional<EpsonPose> pose(std::string_view key);
  // Records a problem the caller found in a value it read (a cross-field check).
  void reject(std::string_view key, std::string_view message);

  // Every recorded problem and every unknown key, one per line; success when there are none.
  Result<void> finish() const;
  const std::string& source() const;

 private:
  struct Impl;
  explicit ConfigFile(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The name of a line terminator's bytes as ConfigFile::terminator() reads it: "cr", "lf", else "crlf".
std::string_view terminator_name(std::string_view bytes);

}  // namespace handeye
