#include <algorithm>

#include "proto/protocol.hpp"
#include "proto/tokens.hpp"

namespace handeye::proto {
namespace {

bool is_blank(std::string_view line) {
  return std::ranges::all_of(line, detail::is_space);
}

}  // namespace

std::vector<LineSplitter::Line> LineSplitter::feed(std::string_view bytes) {
  std::vector<Line> out;
  while (!bytes.empty()) {
    const size_t lf = bytes.find('\n');
    take(bytes.substr(0, lf), lf != std::string_view::npos, out);
    bytes.remove_prefix(lf == std::string_view::npos ? bytes.size() : lf + 1);
  }
  return out;
}

// `chunk` continues the current line; `ends_line` when an LF followed it.
void LineSplitter::take(std::string_view chunk, bool ends_line, std::vector<Line>& out) {
  // A line may hold kMaxLineBytes plus the CR of its CRLF: byte kMaxLineBytes + 1 proves it too long
  // unless it is a CR, and the byte after that CR decides.
  constexpr size_t kHold = kMaxLineBytes + 1;
  if (!discarding_) {
    partial_.append(chunk.substr(0, kHold + 1 - partial_.size()));
    if (partial_.size() > kHold || (partial_.size() == kHold && !partial_.ends_with('\r'))) {
      out.push_back(std::unexpected(ProtoError{
          Code::too_long, "line too long: more than " + std::to_string(kMaxLineBytes) + " bytes"}));
      partial_.clear();
      discarding_ = true;
    }
  }
  if (!ends_line) return;
  if (discarding_) {
    discarding_ = false;
    return;
  }
  if (partial_.ends_with('\r')) partial_.pop_back();
  if (!is_blank(partial_)) out.push_back(std::move(partial_));
  partial_.clear();
}

}  // namespace handeye::proto
