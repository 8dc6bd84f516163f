#include "io/files.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace handeye {
namespace {

std::unexpected<Error> os_error(std::string_view what, const std::filesystem::path& path) {
  return fail(ErrorKind::io, fmt::format("{} {}: {}", what, path.string(), std::strerror(errno)));
}

// Closes the descriptor on every path out of write_file_atomic().
struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

Result<std::string> read_text_file(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    return fail(ErrorKind::io, fmt::format("{}: is a directory", path.string()));
  std::ifstream in(path, std::ios::binary);
  if (!in) return os_error("cannot open", path);
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return os_error("cannot read", path);
  return text.str();
}

Result<void> write_file_atomic(const std::filesystem::path& path, std::string_view content) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const std::filesystem::path tmp = dir / fmt::format(".{}.tmp-{}", path.filename().string(), ::getpid());
  {
    Fd out{::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644)};
    if (out.fd < 0) return os_error("cannot create", tmp);
    for (size_t done = 0; done < content.size();) {
      const ssize_t n = ::write(out.fd, content.data() + done, content.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return os_error("cannot write", tmp);
      done += static_cast<size_t>(n);
    }
    if (::fsync(out.fd) != 0) return os_error("cannot sync", tmp);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const auto err = os_error("cannot rename onto", path);
    ::unlink(tmp.c_str());
    return err;
  }
  Fd d{::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)};
  if (d.fd < 0 || ::fsync(d.fd) != 0) return os_error("cannot sync directory", dir);
  return {};
}

}  // namespace handeye
