#pragma once
// What the fuzzers share: the input as text, and a property check that stops the fuzzer (an abort is a
// crash to libFuzzer, which keeps the input) with the property that failed.

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

namespace handeye::fuzz {

inline std::string_view text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

inline void check(bool property, const char* what) {
  if (property) return;
  std::fprintf(stderr, "fuzz property failed: %s\n", what);
  std::abort();
}

}  // namespace handeye::fuzz
