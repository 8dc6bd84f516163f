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

std::optional<Framing> parse_framing(std::string_view text) {
  if (text == "lines") return Framing::lines;
  if (text == "s7_string") return Framing::s7_string;
  return std::nullopt;
}

bool LineSplitter::pending() const {
  return !partial_.empty() || discarding_ || held_cr_ || !s7_header_.empty() || s7_left_ > 0;
}

// One byte of an S7 STRING: the two header bytes, then `max` stored bytes, of which the first `actual`
// are the request. A string whose actual length exceeds its maximum is no S7 STRING: the stream cannot be
// framed from there, and the error says so (the server closes such a connection).
void LineSplitter::feed_s7(char c, std::vector<Line>& out) {
  if (s7_left_ == 0) {
    s7_header_ += c;
    if (s7_header_.size() < 2) return;
    const int max = static_cast<unsigned char>(s7_header_[0]),
              actual = static_cast<unsigned char>(s7_header_[1]);
    s7_header_.clear();
    if (actual > max) {
      out.push_back(std::unexpected(ProtoError{
          Code::bad_request, "not an S7 STRING (actual length over its maximum): is daemon.framing right?"}));
      return;
    }
    s7_left_ = max;
    s7_take_ = actual;
    partial_.clear();
    if (max == 0) finish(out);  // an empty string: no request
    return;
  }
  --s7_left_;
  if (s7_take_ > 0) {
    --s7_take_;
    if (c == '\n' || c == '\r' || c == '\0')
      s7_take_ = 0;  // a line end inside the text ends the request
    else
      partial_ += c;
  }
  if (s7_left_ == 0) finish(out);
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
  if (framing_ == Framing::s7_string) {
    for (const char c : bytes) feed_s7(c, out);
    return out;
  }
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

}  // namespace handeye::proto
