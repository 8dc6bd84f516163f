#pragma once
// File helpers shared by the CLIs and the daemon. Writes are crash-safe: a reader sees the old file or the
// new one, never a torn one (write a temporary beside it, fsync, rename, fsync the directory).

#include <filesystem>
#include <string>
#include <string_view>

#include "calib/error.hpp"

namespace handeye {

Result<std::string> read_text_file(const std::filesystem::path& path);

Result<void> write_file_atomic(const std::filesystem::path& path, std::string_view content);

}  // namespace handeye
