#include <algorithm>
#include <utility>

#include "proto/protocol.hpp"
#include "proto/tokens.hpp"

namespace handeye::proto {
namespace {

bool is_blank(std::string_view line) {
  return std::ranges::all_of(line, detail::is_space);
}

}  // namespace

std::optional<LineEnd> parse_line_end(std::string_view text) {
  if (text == "lf") return LineEnd::lf;
  if (text == "cr") return LineEnd::cr;
  if (text == "any") return LineEnd::any;
  return std::nullopt;
}

bool LineSplitter::ends_line(char c) const {
  switch (end_) {
    case LineEnd::lf:
      return c == '\n' || c == '\0';
    case LineEnd::cr:
      return c == '\r' || c == '\0';
    case LineEnd::any:
      return c == '\n' || c == '\r' || c == '\0';
  }
  return c == '\n';
}

std::vector<LineSplitter::Line> LineSplitter::feed(std::string_view bytes) {
  std::vector<Line> out;
  for (const char c : bytes) {
    if (std::exchange(after_cr_, false) && c == '\n') continue;  // the LF of a CR LF
    if (held_cr_) {
      held_cr_ = false;
      if (c != '\n') append('\r', out);  // a CR alone: part of the line
    }
    if (end_ == LineEnd::lf && c == '\r') {
      held_cr_ = true;
    } else if (ends_line(c)) {
      finish(out);
      after_cr_ = c == '\r';
    } else {
      append(c, out);
    }
  }
  return out;
}

void LineSplitter::append(char c, std::vector<Line>& out) {
  if (discarding_) return;
  if (partial_.size() == kMaxLineBytes) {
    out.push_back(std::unexpected(
        ProtoError{Code::too_long, "line too long: more than " + std::to_string(kMaxLineBytes) + " bytes"}));
    partial_.clear();
    discarding_ = true;
    return;
  }
  partial_ += c;
}

void LineSplitter::finish(std::vector<Line>& out) {
  if (!std::exchange(discarding_, false) && !is_blank(partial_)) out.push_back(std::move(partial_));
  partial_.clear();
}

std::expected<Tagged, ProtoError> split_tag(std::string_view line) {
  if (!line.starts_with('#')) return Tagged{std::nullopt, line};
  const size_t digits = line.find_first_not_of("0123456789", 1);
  const size_t end = digits == std::string_view::npos ? line.size() : digits;
  if (end < 2 || end > 10 || (end < line.size() && !detail::is_space(line[end])))
    return std::unexpected(ProtoError{Code::bad_request, "a tag is # and 1 to 9 digits, then a space"});
  std::string_view rest = line.substr(end);
  while (!rest.empty() && detail::is_space(rest.front())) rest.remove_prefix(1);
  return Tagged{std::string(line.substr(0, end)), rest};
}

std::string shorten(std::string_view text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return std::string(text);
  if (max_bytes < 3) return std::string(text.substr(0, max_bytes));
  return std::string(text.substr(0, max_bytes - 3)) + "...";
}

std::string fit_reply(std::string line) {
  if (line.size() <= kMaxReplyBody) return line;
  if (line.starts_with("ERR ")) return shorten(line, kMaxReplyBody);
  return format_err(Code::internal, "internal error: a reply over " + std::to_string(kMaxReplyBytes) +
                                        " bytes (see the daemon's log)");
}

}  // namespace handeye::proto
