// OK and ERR lines: formatted by the daemon, parsed by the client tool and the tests.

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <cmath>

#include "proto/protocol.hpp"
#include "proto/tokens.hpp"

namespace handeye::proto {
namespace {

// Text from devices and exceptions must not break the one-line reply: line breaks become spaces, other
// bytes that are not printable ASCII (UTF-8 included) become '?'.
std::string sanitize(std::string_view text) {
  std::string out(text);
  for (char& c : out) {
    const auto byte = static_cast<unsigned char>(c);
    if (c == '\r' || c == '\n')
      c = ' ';
    else if ((byte < 0x20 || byte > 0x7e) && c != '\t')
      c = '?';
  }
  return out;
}

Result<Reply> malformed(std::string_view line, std::string_view what) {
  return fail(ErrorKind::invalid, fmt::format("malformed reply \"{}\": {}", sanitize(line), what));
}

Result<Reply> parse_ok(std::string_view line, std::string_view items) {
  auto tokens = detail::tokenize(items);
  if (!tokens) return malformed(line, tokens.error());
  Reply reply{.ok = true, .fields = {}, .code = Code::internal, .message = {}};
  for (const detail::Token& token : *tokens) {
    if (token.value)
      reply.fields.add(token.key, *token.value);
    else
      reply.fields.word(token.key);
  }
  return reply;
}

Result<Reply> parse_err(std::string_view line, std::string_view rest) {
  const auto text = rest.substr(std::min(rest.find_first_not_of(" \t"), rest.size()));
  const bool three_digits = text.size() >= 3 && std::all_of(text.begin(), text.begin() + 3,
                                                            [](char c) { return c >= '0' && c <= '9'; });
  if (!three_digits || (text.size() > 3 && !detail::is_space(text[3])))
    return malformed(line, "expected a three-digit code after ERR");
  const std::string_view message = text.substr(3);
  const int code = (text[0] - '0') * 100 + (text[1] - '0') * 10 + (text[2] - '0');
  return Reply{
      .ok = false,
      .fields = {},
      .code = static_cast<Code>(code),
      .message = std::string(message.substr(std::min(message.find_first_not_of(" \t"), message.size())))};
}

}  // namespace

std::string_view to_string(Code code) {
  switch (code) {
    case Code::bad_request:
      return "bad request";
    case Code::unauthorized:
      return "unauthorized";
    case Code::forbidden:
      return "forbidden";
    case Code::not_found:
      return "not found";
    case Code::busy:
      return "busy";
    case Code::too_long:
      return "line too long";
    case Code::rejected:
      return "rejected";
    case Code::internal:
      return "internal error";
    case Code::unavailable:
      return "device unavailable";
    case Code::no_space:
      return "disk full";
    case Code::timeout:
      return "device timeout";
  }
  return "error";
}

Fields& Fields::word(std::string_view word) {
  assert(detail::is_word(word) && "a bare word is never quoted");
  items_.push_back(Field{.key = std::string(word), .value = std::nullopt});
  return *this;
}

Fields& Fields::add(std::string_view key, std::string_view value) {
  assert(detail::is_word(key) && "keys are never quoted");
  items_.push_back(Field{.key = std::string(key), .value = std::string(value)});
  return *this;
}

Fields& Fields::add(std::string_view key, std::int64_t value) {
  return add(key, fmt::to_string(value));
}

std::optional<std::string_view> Fields::get(std::string_view key) const {
  const auto it = std::ranges::find_if(items_, [&](const Field& f) { return f.value && f.key == key; });
  if (it == items_.end()) return std::nullopt;
  return *it->value;
}

bool Fields::has_word(std::string_view word) const {
  return std::ranges::any_of(items_, [&](const Field& f) { return !f.value && f.key == word; });
}

std::string format_ok(const Fields& fields) {
  std::string line = "OK";
  for (const Field& f : fields.items()) {
    line += ' ';
    line += f.key;
    if (f.value) line += '=' + detail::quote_if_needed(sanitize(*f.value));
  }
  return line;
}

std::string format_err(Code code, std::string_view message) {
  return fmt::format("ERR {} {}", static_cast<int>(code),
                     message.empty() ? to_string(code) : sanitize(message));
}

std::string format_number(double value, int decimals) {
  if (std::isnan(value)) return "nan";
  std::string text = fmt::format("{:.{}f}", value, decimals);
  // A negative value that rounds to zero would read "-0.000": the sign carries no information there.
  if (text.starts_with('-') && text.find_first_not_of("0.", 1) == std::string::npos) text.erase(0, 1);
  return text;
}

std::string format_numbers(std::span<const double> values, int decimals) {
  std::string text;
  for (const double v : values) {
    if (!text.empty()) text += ',';
    text += format_number(v, decimals);
  }
  return text;
}

Reply ok_reply(Fields fields) {
  return Reply{.ok = true, .fields = std::move(fields), .code = Code::internal, .message = {}};
}

Reply err_reply(Code code, std::string message) {
  return Reply{.ok = false, .fields = {}, .code = code, .message = std::move(message)};
}

std::string format_reply(const Reply& reply) {
  if (!reply.ok) return shorten(format_err(reply.code, reply.message), kMaxReplyBody);
  std::string line = format_ok(reply.fields);
  if (line.size() <= kMaxReplyBody) return line;
  return format_err(Code::internal, "internal error: a reply over " + std::to_string(kMaxReplyBytes) +
                                        " bytes (see the daemon's log)");
}

// Quoting may lengthen a value, so the line is measured again after each cut.
void shorten_to_fit(Fields& fields, std::string_view key) {
  const auto value = fields.get(key);
  if (!value) return;
  const std::string full(*value);
  const auto with = [&](size_t room) {
    Fields out;
    for (const Field& f : fields.items()) {
      if (!f.value)
        out.word(f.key);
      else
        out.add(f.key, f.key == key ? shorten(full, room) : *f.value);
    }
    return out;
  };
  Fields out = fields;
  for (size_t room = full.size(); format_ok(out).size() > kMaxReplyBody && room > 0;) {
    room -= std::min(room, format_ok(out).size() - kMaxReplyBody);
    out = with(room);
  }
  fields = std::move(out);
}

Result<Reply> parse_reply(std::string_view line) {
  if (line.ends_with('\r')) line.remove_suffix(1);
  if (std::string bad = detail::check_printable(line); !bad.empty()) return malformed(line, bad);
  const size_t end = std::min(line.find_first_of(" \t"), line.size());
  const std::string_view head = line.substr(0, end);
  if (head == "OK") return parse_ok(line, line.substr(end));
  if (head == "ERR") return parse_err(line, line.substr(end));
  return malformed(line, "expected OK or ERR first");
}

}  // namespace handeye::proto
