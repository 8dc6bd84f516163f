#pragma once
// File helpers shared by the CLIs and the daemon. Writes are crash-safe: a reader sees the old file or the
// new one, never a torn one (write a temporary beside it, fsync, rename, fsync the directory).

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace handeye {

// The largest file read_text_file() reads. The text files read here (dataset.json, sensor.yaml, points CSVs,
// results, run.json, configuration) are kilobytes to a few megabytes (dataset.json of 10,000 captures:
// 2 MB); anything larger is not one of them, and reading it whole would only take the memory.
inline constexpr std::uintmax_t kMaxTextFileBytes = std::uintmax_t{64} << 20;

// A regular file's bytes, at most max_bytes of them (more is an error naming the file). A directory, device,
// FIFO or socket is an error: /dev/zero would never end, a FIFO could block for ever.
Result<std::string> read_file(const std::filesystem::path& path, std::uintmax_t max_bytes);
Result<std::string> read_text_file(const std::filesystem::path& path);  // read_file(path, kMaxTextFileBytes)

Result<void> write_file_atomic(const std::filesystem::path& path, std::string_view content);

}  // namespace handeye
