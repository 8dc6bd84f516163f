#include "io/config_file.hpp"

#include <fmt/format.h>

#include <toml++/toml.h>
#include <array>
#include <cmath>
#include <set>

#include "io/files.hpp"

namespace handeye {
namespace {

std::string_view type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    default:
      return "a date or time";
  }
}

}  // namespace

struct ConfigFile::Impl {
  std::string source;
  toml::table table;
  std::vector<std::string> problems;
  std::set<std::string, std::less<>> read;  // keys a getter asked for

  const toml::node* find(std::string_view key) {
    read.emplace(key);
    return table.at_path(key).node();
  }

  std::string where(const toml::node* node) const {
    if (!node || !node->source().begin) return source;
    return fmt::format("{}:{}:{}", source, node->source().begin.line, node->source().begin.column);
  }

  void expected(const toml::node* node, std::string_view key, std::string_view what) {
    problems.push_back(fmt::format("{}: {}: expected {}, got {}", where(node), key, what, type_name(*node)));
  }

  // TOML has nan and inf, and a NaN passes every range check: no setting may be either (a NaN in a pose
  // would be sent to the robot).
  bool finite(const toml::node* node, std::string_view key, double value) {
    if (std::isfinite(value)) return true;
    problems.push_back(fmt::format("{}: {}: expected a finite number, got {}", where(node), key, value));
    return false;
  }

  void out_of_range(const toml::node* node, std::string_view key, double value, double min, double max) {
    problems.push_back(fmt::format("{}: {}: {} is outside {}..{}", where(node), key, value, min, max));
  }

  // Leaves (values and arrays) that no getter read, depth first, in file order.
  void unknown(const toml::table& t, const std::string& prefix, std::vector<std::string>& out) const {
    for (auto&& [k, v] : t) {
      const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      if (const toml::table* sub = v.as_table(); sub && !read.contains(key))
        unknown(*sub, key, out);
      else if (!read.contains(key))
        out.push_back(fmt::format("{}: unknown key \"{}\"", where(&v), key));
    }
  }
};

ConfigFile::ConfigFile(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ConfigFile::ConfigFile(ConfigFile&&) noexcept = default;
ConfigFile& ConfigFile::operator=(ConfigFile&&) noexcept = default;
ConfigFile::~ConfigFile() = default;

Result<ConfigFile> ConfigFile::load(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return std::unexpected(text.error());
  return parse(*text, path.string());
}

Result<ConfigFile> ConfigFile::parse(std::string_view text, std::string source) {
  auto impl = std::make_unique<Impl>();
  impl->source = std::move(source);
  try {
    impl->table = toml::parse(text, impl->source);
  } catch (const toml::parse_error& e) {
    return fail(ErrorKind::invalid, fmt::format("{}:{}:{}: {}", impl->source, e.source().begin.line,
                                                e.source().begin.column, e.description()));
  }
  return ConfigFile(std::move(impl));
}

bool ConfigFile::has(std::string_view key) const {
  return impl_->table.at_path(key).node() != nullptr;
}

double ConfigFile::number(std::string_view key, double fallback, double min, double max) {
  const toml::node* node = impl_->find(key);
  if (!node) return fallback;
  const std::optional<double> v = node->is_number() ? node->value<double>() : std::nullopt;
  if (!v) {
    impl_->expected(node, key, "a number");
    return fallback;
  }
  if (!impl_->finite(node, key, *v)) return fallback;
  if (*v < min || *v > max) {
    impl_->out_of_range(node, key, *v, min, max);
    return fallback;
  }
  return *v;
}

int ConfigFile::integer(std::string_view key, int fallback, int min, int max) {
  const toml::node* node = impl_->find(key);
  if (!node) return fallback;
  if (!node->is_integer()) {
    impl_->expected(node, key, "an integer");
    return fallback;
  }
  const std::int64_t v = *node->value<std::int64_t>();
  if (v < min || v > max) {
    impl_->out_of_range(node, key, static_cast<double>(v), min, max);
    return fallback;
  }
  return static_cast<int>(v);
}

bool ConfigFile::boolean(std::string_view key, bool fallback) {
  const toml::node* node = impl_->find(key);
  if (!node) return fallback;
  if (!node->is_boolean()) {
    impl_->expected(node, key, "true or false");
    return fallback;
  }
  return *node->value<bool>();
}

std::string ConfigFile::string(std::string_view key, std::string fallback) {
  const toml::node* node = impl_->find(key);
  if (!node) return fallback;
  if (!node->is_string()) {
    impl_->expected(node, key, "a string");
    return fallback;
  }
  return *node->value<std::string>();
}

std::string ConfigFile::choice(std::string_view key, std::string fallback,
                               const std::vector<std::string>& choices) {
  const toml::node* node = impl_->find(key);
  const std::string v = string(key, fallback);
  if (!node || !node->is_string() || std::ranges::find(choices, v) != choices.end()) return v;
  impl_->problems.push_back(fmt::format("{}: {}: expected one of {}, got \"{}\"", impl_->where(node), key,
                                        fmt::join(choices, ", "), v));
  return fallback;
}

std::chrono::milliseconds ConfigFile::seconds(std::string_view key, std::chrono::milliseconds fallback,
                                              double max_s) {
  return std::chrono::milliseconds(
      std::llround(1000.0 * number(key, static_cast<double>(fallback.count()) / 1000.0, 0.0, max_s)));
}

std::string_view terminator_name(std::string_view bytes) {
  return bytes == "\r" ? "cr" : bytes == "\n" ? "lf" : "crlf";
}

std::string ConfigFile::terminator(std::string_view key, std::string_view fallback) {
  const std::string name = choice(key, std::string(terminator_name(fallback)), {"crlf", "cr", "lf"});
  return name == "cr" ? "\r" : name == "lf" ? "\n" : "\r\n";
}

std::optional<std::vector<double>> ConfigFile::numbers(std::string_view key, size_t count,
                                                       std::string_view what) {
  const toml::node* node = impl_->find(key);
  if (!node) return std::nullopt;
  const toml::array* a = node->as_array();
  std::vector<double> values;
  for (size_t i = 0; a && a->size() == count && i < count && (*a)[i].is_number(); ++i)
    values.push_back(*(*a)[i].value<double>());
  if (values.size() != count) {
    impl_->problems.push_back(fmt::format("{}: {}: expected {}", impl_->where(node), key, what));
    return std::nullopt;
  }
  for (size_t i = 0; i < count; ++i)
    if (!impl_->finite(&(*a)[i], fmt::format("{}[{}]", key, i), values[i])) return std::nullopt;
  return values;
}

std::optional<std::vector<std::string>> ConfigFile::strings(std::string_view key, std::string_view what) {
  const toml::node* node = impl_->find(key);
  if (!node) return std::nullopt;
  const toml::array* a = node->as_array();
  std::vector<std::string> values;
  for (size_t i = 0; a && i < a->size() && (*a)[i].is_string(); ++i)
    values.push_back(*(*a)[i].value<std::string>());
  if (a && values.size() == a->size()) return values;
  impl_->problems.push_back(fmt::format("{}: {}: expected {}", impl_->where(node), key, what));
  return std::nullopt;
}

std::optional<EpsonPose> ConfigFile::pose(std::string_view key) {
  const auto p = numbers(key, 6, "six numbers [X, Y, Z, U, V, W] (mm, deg)");
  if (!p) return std::nullopt;
  return EpsonPose{(*p)[0], (*p)[1], (*p)[2], (*p)[3], (*p)[4], (*p)[5]};
}

void ConfigFile::reject(std::string_view key, std::string_view message) {
  impl_->problems.push_back(fmt::format("{}: {}: {}", impl_->where(impl_->find(key)), key, message));
}

Result<void> ConfigFile::finish() const {
  std::vector<std::string> problems = impl_->problems;
  impl_->unknown(impl_->table, "", problems);
  if (problems.empty()) return {};
  return fail(ErrorKind::invalid, fmt::format("{}", fmt::join(problems, "\n")));
}

const std::string& ConfigFile::source() const {
  return impl_->source;
}

}  // namespace handeye
