#include "engine/core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <string>

#include "engine/core/error.h"

namespace fs = std::filesystem;

namespace fl {

namespace {

std::string errnoText() { return std::strerror(errno); }

void fsyncPath(const fs::path& p, bool directory) {
  const int fd = ::open(p.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

std::string uniqueSuffix() {
  static std::atomic<unsigned> counter{0};
  return std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1));
}

}  // namespace

void atomicWriteFile(const fs::path& path, std::string_view bytes, bool keepBackup) {
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  const fs::path tmp = dir / ("." + path.filename().string() + ".tmp." + uniqueSuffix());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw Error(path.string(), "cannot create temporary file: " + errnoText());
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string msg = errnoText();
      ::close(fd);
      fs::remove(tmp, ec);
      throw Error(path.string(), "write failed: " + msg);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string msg = errnoText();
    fs::remove(tmp, ec);
    throw Error(path.string(), "cannot flush to disk: " + msg);
  }
  if (keepBackup && fs::exists(path, ec)) {
    const fs::path backup = path.string() + "~";
    fs::copy_file(path, backup, fs::copy_options::overwrite_existing, ec);
    if (!ec) fsyncPath(backup, false);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string msg = errnoText();
    fs::remove(tmp, ec);
    throw Error(path.string(), "cannot replace file: " + msg);
  }
  fsyncPath(dir, true);
}

StagedDirectory::StagedDirectory(fs::path target) : target_(std::move(target)) {
  const fs::path abs = fs::absolute(target_);
  const fs::path parent = abs.parent_path();
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) throw Error(parent.string(), "cannot create directory: " + ec.message());
  temp_ = parent / ("." + abs.filename().string() + ".partial." + uniqueSuffix());
  fs::create_directories(temp_, ec);
  if (ec) throw Error(temp_.string(), "cannot create directory: " + ec.message());
}

StagedDirectory::~StagedDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(temp_, ec);
  }
}

void StagedDirectory::commit() {
  std::error_code ec;
  if (!fs::exists(target_, ec)) {
    fs::rename(temp_, target_, ec);
    if (ec) throw Error(target_.string(), "cannot move output into place: " + ec.message());
    committed_ = true;
    fsyncPath(fs::absolute(target_).parent_path(), true);
    return;
  }
  if (!fs::is_directory(target_, ec))
    throw Error(target_.string(), "output path exists and is not a directory");
  // Target exists: move each staged entry over (each rename is atomic).
  for (const auto& entry : fs::directory_iterator(temp_)) {
    const fs::path dest = target_ / entry.path().filename();
    if (fs::is_directory(dest, ec) && entry.is_directory()) fs::remove_all(dest, ec);
    fs::rename(entry.path(), dest, ec);
    if (ec) throw Error(dest.string(), "cannot move output into place: " + ec.message());
  }
  fs::remove_all(temp_, ec);
  committed_ = true;
  fsyncPath(target_, true);
}

}  // namespace fl
