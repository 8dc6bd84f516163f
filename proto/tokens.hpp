#pragma once
// The token syntax that requests and OK replies share (proto/PROTOCOL.md, "Lines and tokens"). Internal to
// handeye_proto.

#include <expected>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace handeye::proto::detail {

// A word or `key=value`, separated from the next by spaces or tabs.
struct Token {
  std::string_view text;             // as written, for messages
  std::string key;                   // the word, or the key of key=value
  std::optional<std::string> value;  // unquoted and unescaped; absent for a bare word
};

inline bool is_space(char c) {
  return c == ' ' || c == '\t';
}
// Printable ASCII except the characters that delimit tokens or quoted values.
inline bool is_word_char(char c) {
  return c > ' ' && c < 0x7f && c != '"' && c != '\\' && c != '=';
}
bool is_word(std::string_view s);

// Empty when every byte is printable ASCII or a tab, else a message naming the first offender.
std::string check_printable(std::string_view line);
// Expects check_printable(line) to have passed; the error is a message naming the column.
std::expected<std::vector<Token>, std::string> tokenize(std::string_view line);

// The value as a token: bare when it is a non-empty word, else in double quotes with \" and \\.
std::string quote_if_needed(std::string_view value);

}  // namespace handeye::proto::detail
