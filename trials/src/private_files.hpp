// Files of an upload written into a private temporary directory, for code
// that reads paths (the mesh importer, the demonstration import): nothing
// is ever written outside that directory. Internal to trials/.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::trials {

// A private directory (mode 0700) under the system temporary directory,
// removed with everything in it when the object goes away. path() is empty
// when it could not be made.
class TempDir {
 public:
  explicit TempDir(const char* prefix = "grasplab_object_");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Writes the files under dir. Each path is checked (storage::
// check_object_file_path: relative, no "..") and each file created new
// (O_EXCL) without following links. Errors name the file (field "files[i]").
Status materialise(const std::filesystem::path& dir, const std::vector<storage::ObjectFile>& files);

// s with every occurrence of dir (and "dir/") taken out: messages name
// files as they were uploaded, never the temporary path.
std::string strip_dir(std::string s, const std::filesystem::path& dir);

}  // namespace grasplab::trials
