#pragma once
// Atomic writes: write to a temp file beside the target, fsync, rename over the target, fsync
// the directory. A crash or error leaves either the old file or the new one, never half of one.
#include <filesystem>
#include <functional>
#include <string_view>

namespace fl {

// Writes `bytes` to `path` atomically. If `keepBackup`, an existing file is first kept as
// `path~` (the previous version). Throws fl::Error naming the path on failure.
void atomicWriteFile(const std::filesystem::path& path, std::string_view bytes,
                     bool keepBackup = false);

// An output directory built in a temp sibling and renamed into place on commit(); if the
// object is destroyed without commit() (error, cancel), the temp dir is removed and an
// existing target directory is left untouched. Files are written into tempPath().
class StagedDirectory {
 public:
  explicit StagedDirectory(std::filesystem::path target);
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  const std::filesystem::path& tempPath() const { return temp_; }
  const std::filesystem::path& targetPath() const { return target_; }
  // Moves the staged files into the target directory (created if missing). Files already in
  // the target that the job did not write are kept; files it wrote replace the old ones.
  void commit();

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

}  // namespace fl
