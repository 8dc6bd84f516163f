#include "proto/tokens.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace handeye::proto::detail {
namespace {

using Unexpected = std::unexpected<std::string>;

// Column numbers in messages count from 1, as an editor shows them.
Unexpected error_at(size_t pos, std::string_view what) {
  return Unexpected(fmt::format("{} at column {}", what, pos + 1));
}

std::string_view read_word(std::string_view line, size_t& pos) {
  const size_t start = pos;
  while (pos < line.size() && is_word_char(line[pos])) ++pos;
  return line.substr(start, pos - start);
}

// pos is at the opening quote; on success it is just past the closing one.
std::expected<std::string, std::string> read_quoted(std::string_view line, size_t& pos) {
  const size_t open = pos++;
  std::string value;
  while (pos < line.size()) {
    const char c = line[pos++];
    if (c == '"') return value;
    if (c == '\\') {
      if (pos == line.size() || (line[pos] != '"' && line[pos] != '\\'))
        return error_at(pos - 1, "bad escape (only \\\" and \\\\ are escapes)");
      value += line[pos++];
    } else {
      value += c;
    }
  }
  return error_at(open, "unterminated quote");
}

std::expected<Token, std::string> read_token(std::string_view line, size_t& pos) {
  const size_t start = pos;
  Token token;
  token.key = read_word(line, pos);
  if (pos < line.size() && line[pos] == '=') {
    if (token.key.empty()) return error_at(pos, "'=' without a key before it");
    ++pos;
    if (pos < line.size() && line[pos] == '"') {
      auto value = read_quoted(line, pos);
      if (!value) return Unexpected(value.error());
      token.value = std::move(*value);
    } else {
      token.value = std::string(read_word(line, pos));
    }
  }
  if (pos < line.size() && !is_space(line[pos]))
    return Unexpected(
        fmt::format("unexpected '{}' at column {} (a value with spaces, tabs, \", \\ or = is "
                    "written key=\"...\")",
                    line[pos], pos + 1));
  token.text = line.substr(start, pos - start);
  return token;
}

}  // namespace

bool is_word(std::string_view s) {
  return !s.empty() && std::ranges::all_of(s, is_word_char);
}

std::string check_printable(std::string_view line) {
  for (size_t i = 0; i < line.size(); ++i) {
    const auto byte = static_cast<unsigned char>(line[i]);
    if ((byte < 0x20 || byte > 0x7e) && byte != '\t')
      return fmt::format("byte 0x{:02x} at column {} is not printable ASCII", byte, i + 1);
  }
  return {};
}

std::expected<std::vector<Token>, std::string> tokenize(std::string_view line) {
  std::vector<Token> tokens;
  size_t pos = 0;
  while (true) {
    while (pos < line.size() && is_space(line[pos])) ++pos;
    if (pos == line.size()) return tokens;
    auto token = read_token(line, pos);
    if (!token) return Unexpected(token.error());
    tokens.push_back(std::move(*token));
  }
}

std::string quote_if_needed(std::string_view value) {
  if (is_word(value)) return std::string(value);
  std::string quoted = "\"";
  for (const char c : value) {
    if (c == '"' || c == '\\') quoted += '\\';
    quoted += c;
  }
  return quoted += '"';
}

}  // namespace handeye::proto::detail
