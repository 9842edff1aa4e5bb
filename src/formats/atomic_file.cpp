#include "formats/atomic_file.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/error.hpp"

namespace boram {
namespace {

// Removes the temporary files ".BASE.tmp-PID-XXXXXX" in `dir` left by writes
// of BASE that were killed: those whose process no longer exists. A file of a
// writer still running (or of an unrelated process that reused the PID) is
// left alone.
void remove_stale_temporaries(const std::string& dir, const std::string& prefix) {
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) return;
  while (const dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    char* end = nullptr;
    const long pid = std::strtol(name.c_str() + prefix.size(), &end, 10);
    if (pid <= 0 || end == nullptr || *end != '-' || pid == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
      ::unlink((dir + "/" + name).c_str());
    }
  }
  ::closedir(d);
}

}  // namespace

void write_file_atomically(const std::string& path, std::string_view contents) {
  std::string dir = ".";
  auto slash = path.find_last_of('/');
  if (slash != std::string::npos) dir = slash == 0 ? "/" : path.substr(0, slash);
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  // The temporary never has the output's name: ".BASE.tmp-PID-XXXXXX".
  const std::string prefix = "." + base + ".tmp-";
  remove_stale_temporaries(dir, prefix);
  std::string tmpl = dir + "/" + prefix + std::to_string(::getpid()) + "-XXXXXX";
  int fd = mkstemp(tmpl.data());
  if (fd < 0) {
    throw Error(fmt::format("{}: cannot write: {}", path, std::strerror(errno)));
  }
  const char* data = contents.data();
  size_t left = contents.size();
  while (left > 0) {
    ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      int err = errno;
      ::close(fd);
      ::unlink(tmpl.c_str());
      throw Error(fmt::format("{}: cannot write: {}", path, std::strerror(err)));
    }
    data += n;
    left -= static_cast<size_t>(n);
  }
  // Keep the permissions an ordinary new file gets (mkstemp makes it 0600).
  mode_t mask = umask(0);
  umask(mask);
  fchmod(fd, 0666 & ~mask);
  // The contents reach the disk before the name points at them.
  const int synced = ::fsync(fd);
  int err = errno;
  const int closed = ::close(fd);
  if (closed != 0 && synced == 0) err = errno;
  if (synced != 0 || closed != 0) {
    ::unlink(tmpl.c_str());
    throw Error(fmt::format("{}: cannot write: {}", path, std::strerror(err)));
  }
  if (std::rename(tmpl.c_str(), path.c_str()) != 0) {
    err = errno;
    ::unlink(tmpl.c_str());
    throw Error(fmt::format("{}: cannot write: {}", path, std::strerror(err)));
  }
  // And the rename itself: the folder's entry is made durable. Best effort:
  // the new file is in place either way, and some file systems refuse to
  // sync a folder.
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

std::string move_to_numbered_backup(const std::string& path) {
  for (int n = 1; n < 100000; ++n) {
    const std::string backup = fmt::format("{}.~{}~", path, n);
    // A hard link under the new name fails rather than replace a file; the
    // old name is removed once the new one holds the file.
    if (::link(path.c_str(), backup.c_str()) == 0) {
      if (::unlink(path.c_str()) != 0) {
        const int err = errno;
        ::unlink(backup.c_str());
        throw Error(fmt::format("{}: cannot move it aside: {}", path, std::strerror(err)));
      }
      return backup;
    }
    if (errno == EEXIST) continue;
    // A file system without hard links: rename, checking first.
    if (errno == EPERM || errno == EOPNOTSUPP || errno == EXDEV) {
      struct stat st {};
      if (::lstat(backup.c_str(), &st) == 0) continue;
      if (std::rename(path.c_str(), backup.c_str()) == 0) return backup;
    }
    throw Error(fmt::format("{}: cannot keep it as {}: {}", path, backup, std::strerror(errno)));
  }
  throw Error(fmt::format("{}: no free backup name {}.~N~", path, path));
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot open", path));
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

}  // namespace boram
