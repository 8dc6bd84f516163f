#include "io/files.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>

namespace handeye {
namespace {

// A full disk is its own kind: the PLC is told the disk is full, not that a file failed.
std::unexpected<Error> os_error(std::string_view what, const std::filesystem::path& path) {
  if (errno == ENOSPC || errno == EDQUOT)
    return fail(ErrorKind::no_space,
                fmt::format("disk full: {} {}: {}", what, path.string(), std::strerror(errno)));
  return fail(ErrorKind::io, fmt::format("{} {}: {}", what, path.string(), std::strerror(errno)));
}

// Closes the descriptor on every path out of the function that opened it.
struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

Result<std::string> read_file(const std::filesystem::path& path, std::uintmax_t max_bytes) {
  // O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused below, as every non-regular file).
  Fd in{::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK)};
  if (in.fd < 0) return os_error("cannot open", path);
  struct stat st {};
  if (::fstat(in.fd, &st) != 0) return os_error("cannot stat", path);
  if (S_ISDIR(st.st_mode)) return fail(ErrorKind::io, fmt::format("{}: is a directory", path.string()));
  if (!S_ISREG(st.st_mode)) return fail(ErrorKind::io, fmt::format("{}: not a regular file", path.string()));
  const auto too_large = [&] {
    return fail(ErrorKind::invalid,
                fmt::format("{}: larger than {} bytes, the most a file of its kind may have", path.string(),
                            max_bytes));
  };
  if (static_cast<std::uintmax_t>(st.st_size) > max_bytes) return too_large();
  std::string text;
  text.reserve(static_cast<size_t>(st.st_size));
  std::array<char, 65536> buf;
  while (true) {  // to the end, not st_size: the file may have grown since (then the cap still holds)
    const ssize_t n = ::read(in.fd, buf.data(), buf.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return os_error("cannot read", path);
    if (n == 0) return text;
    if (text.size() + static_cast<size_t>(n) > max_bytes) return too_large();
    text.append(buf.data(), static_cast<size_t>(n));
  }
}

Result<std::string> read_text_file(const std::filesystem::path& path) {
  return read_file(path, kMaxTextFileBytes);
}

namespace {

// The whole content in `tmp`, on disk.
Result<void> write_synced(const std::filesystem::path& tmp, std::string_view content) {
  Fd out{::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644)};
  if (out.fd < 0) return os_error("cannot create", tmp);
  for (size_t done = 0; done < content.size();) {
    const ssize_t n = ::write(out.fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return os_error("cannot write", tmp);
    done += static_cast<size_t>(n);
  }
  if (::fsync(out.fd) != 0) return os_error("cannot sync", tmp);
  return {};
}

}  // namespace

Result<void> write_file_atomic(const std::filesystem::path& path, std::string_view content) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const std::filesystem::path tmp = dir / fmt::format(".{}.tmp-{}", path.filename().string(), ::getpid());
  // A temporary file left by a failure would hold the space a full disk needs back.
  auto written = write_synced(tmp, content);
  if (written && ::rename(tmp.c_str(), path.c_str()) != 0) written = os_error("cannot rename onto", path);
  if (!written) {
    ::unlink(tmp.c_str());
    return written;
  }
  Fd d{::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)};
  if (d.fd < 0 || ::fsync(d.fd) != 0) return os_error("cannot sync directory", dir);
  return {};
}

}  // namespace handeye
