#include "io/tar_archive.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <memory>
#include <vector>

namespace handeye {
namespace fs = std::filesystem;
namespace {

struct ArchiveDeleter {
  void operator()(archive* a) const { archive_write_free(a); }
};
struct EntryDeleter {
  void operator()(archive_entry* e) const { archive_entry_free(e); }
};

la_ssize_t to_sink(archive*, void* sink, const void* buffer, size_t length) {
  const bool taken = (*static_cast<const ByteSink*>(sink))({static_cast<const char*>(buffer), length});
  return taken ? static_cast<la_ssize_t>(length) : -1;
}

Error archive_error(archive* a, const fs::path& where) {
  const char* why = archive_error_string(a);
  return {ErrorKind::io, fmt::format("{}: archive: {}", where.string(), why ? why : "the client went away")};
}

std::time_t seconds_since_epoch(fs::file_time_type t) {
  return std::chrono::system_clock::to_time_t(
      std::chrono::time_point_cast<std::chrono::system_clock::duration>(std::chrono::file_clock::to_sys(t)));
}

std::unique_ptr<archive_entry, EntryDeleter> entry_for(const std::string& name, bool directory,
                                                       la_int64_t size, fs::file_time_type mtime) {
  std::unique_ptr<archive_entry, EntryDeleter> e(archive_entry_new());
  archive_entry_set_pathname(e.get(), name.c_str());
  archive_entry_set_filetype(e.get(), directory ? AE_IFDIR : AE_IFREG);
  archive_entry_set_perm(e.get(), directory ? 0755 : 0644);
  archive_entry_set_size(e.get(), directory ? 0 : size);
  archive_entry_set_mtime(e.get(), seconds_since_epoch(mtime), 0);
  return e;
}

// One regular file: its header with the size of what was opened, then its bytes.
Result<void> add_file(archive* a, const fs::path& path, const std::string& name) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return fail(ErrorKind::io, fmt::format("{}: cannot open", path.string()));
  const la_int64_t size = in.tellg();
  in.seekg(0);
  std::error_code ec;
  const auto mtime = fs::last_write_time(path, ec);
  auto e = entry_for(name, false, size, ec ? fs::file_time_type() : mtime);
  if (archive_write_header(a, e.get()) != ARCHIVE_OK) return std::unexpected(archive_error(a, path));
  std::vector<char> buffer(1 << 16);
  for (la_int64_t left = size; left > 0;) {
    in.read(buffer.data(), static_cast<std::streamsize>(std::min<la_int64_t>(left, buffer.size())));
    const std::streamsize n = in.gcount();
    if (n <= 0) return fail(ErrorKind::io, fmt::format("{}: cut short while archived", path.string()));
    if (archive_write_data(a, buffer.data(), static_cast<size_t>(n)) != n)
      return std::unexpected(archive_error(a, path));
    left -= n;
  }
  return {};
}

}  // namespace

Result<void> write_tar(const fs::path& dir, std::string_view root, const ByteSink& sink) {
  std::error_code ec;
  std::vector<fs::directory_entry> entries;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file(ec) || it->is_directory(ec)) entries.push_back(*it);
  if (ec) return fail(ErrorKind::io, fmt::format("{}: {}", dir.string(), ec.message()));
  std::ranges::sort(entries, {}, [](const fs::directory_entry& e) { return e.path(); });

  std::unique_ptr<archive, ArchiveDeleter> a(archive_write_new());
  archive_write_set_format_pax_restricted(a.get());   // ustar, with pax headers only where ustar falls short
  archive_write_set_bytes_in_last_block(a.get(), 1);  // no padding past the end-of-archive blocks
  if (archive_write_open(a.get(), const_cast<ByteSink*>(&sink), nullptr, to_sink, nullptr) != ARCHIVE_OK)
    return std::unexpected(archive_error(a.get(), dir));
  if (archive_write_header(a.get(),
                           entry_for(std::string(root) + "/", true, 0, fs::last_write_time(dir, ec)).get()) !=
      ARCHIVE_OK)
    return std::unexpected(archive_error(a.get(), dir));
  for (const fs::directory_entry& e : entries) {
    const std::string name = fmt::format("{}/{}", root, e.path().lexically_relative(dir).string());
    if (e.is_directory(ec)) {
      if (archive_write_header(a.get(), entry_for(name + "/", true, 0, e.last_write_time(ec)).get()) !=
          ARCHIVE_OK)
        return std::unexpected(archive_error(a.get(), e.path()));
    } else if (auto ok = add_file(a.get(), e.path(), name); !ok) {
      return ok;
    }
  }
  if (archive_write_close(a.get()) != ARCHIVE_OK) return std::unexpected(archive_error(a.get(), dir));
  return {};
}

}  // namespace handeye
