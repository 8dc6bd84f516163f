#pragma once
// A number written as text (a protocol field, a CSV cell, a controller's reply): the whole string or
// nothing. std::from_chars syntax, whatever the locale: no leading or trailing spaces, no "0x", for an
// integer no fraction or exponent, and out of range is no number; "inf" and "nan" are floating-point
// numbers (check std::isfinite where they are not wanted). A leading '+' only where the caller accepts one
// (from_chars takes none); "+-1" is never a number. Header-only, so that proto/ uses it without linking
// calib, as it uses error.hpp.

#include <charconv>
#include <optional>
#include <string_view>
#include <system_error>

namespace handeye {

enum class LeadingPlus { rejected, accepted };

template <typename T>
std::optional<T> parse_number(std::string_view text, LeadingPlus plus = LeadingPlus::rejected) {
  if (plus == LeadingPlus::accepted && text.starts_with('+')) {
    text.remove_prefix(1);
    if (text.starts_with('-')) return std::nullopt;
  }
  T value{};
  const char* end = text.data() + text.size();
  const auto [stop, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || stop != end) return std::nullopt;
  return value;
}

}  // namespace handeye
