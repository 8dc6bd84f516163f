#pragma once
// A directory as a tar archive (POSIX pax, as GNU and BSD tar read it), written piece by piece through a
// callback: a run directory is tens of megabytes of images, which a download need not hold in memory.
// libarchive writes the format.

#include <filesystem>
#include <functional>
#include <string_view>

#include "core/error.hpp"

namespace handeye {

// Takes the next piece of the archive; false when it cannot (the client went away): the writing stops.
using ByteSink = std::function<bool(std::string_view piece)>;

// `dir` and everything under it, its entries named root/<path under dir>, sorted so that the same tree
// makes the same listing. Regular files and directories only (a link or a socket there is skipped). A
// file is archived as it is when opened: one replaced meanwhile (dataset.json, written by rename) is
// either the old or the new, whole.
Result<void> write_tar(const std::filesystem::path& dir, std::string_view root, const ByteSink& sink);

}  // namespace handeye
