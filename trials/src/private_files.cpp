#include "private_files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cstdlib>

#include "grasplab/storage/object_archive.hpp"

namespace grasplab::trials {

namespace fs = std::filesystem;

TempDir::TempDir(const char* prefix) {
  std::string tmpl = (fs::temp_directory_path() / (std::string(prefix) + "XXXXXX")).string();
  if (char* p = mkdtemp(tmpl.data())) path_ = p;
}

TempDir::~TempDir() {
  std::error_code ec;
  if (!path_.empty()) fs::remove_all(path_, ec);
}

Status materialise(const fs::path& dir, const std::vector<storage::ObjectFile>& files) {
  if (dir.empty()) return make_error("io_error", "cannot create a temporary directory");
  for (std::size_t i = 0; i < files.size(); ++i) {
    const std::string field = "files[" + std::to_string(i) + "]";
    if (Status st = storage::check_object_file_path(field, files[i].path); !st.ok()) return st;
    const fs::path target = (dir / files[i].path).lexically_normal();
    const auto rel = target.lexically_relative(dir);
    if (rel.empty() || *rel.begin() == "..")
      return make_error("invalid_argument", "file " + files[i].path + " escapes its folder", field);
    std::error_code ec;
    fs::create_directories(target.parent_path(), ec);
    if (ec) return make_error("io_error", "cannot create the folder of " + files[i].path, field);
    const int fd =
        ::open(target.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
    if (fd < 0)
      return make_error("invalid_argument", "cannot write " + files[i].path + " (a duplicate?)",
                        field);
    std::size_t done = 0;
    while (done < files[i].bytes.size()) {
      const ssize_t n = ::write(fd, files[i].bytes.data() + done, files[i].bytes.size() - done);
      if (n <= 0) {
        ::close(fd);
        return make_error("io_error", "cannot write " + files[i].path + " (disk full?)", field);
      }
      done += static_cast<std::size_t>(n);
    }
    ::close(fd);
  }
  return ok_status();
}

std::string strip_dir(std::string s, const fs::path& dir) {
  const std::string prefix = dir.string() + "/";
  for (std::size_t at = s.find(prefix); at != std::string::npos; at = s.find(prefix))
    s.erase(at, prefix.size());
  const std::string bare = dir.string();
  for (std::size_t at = s.find(bare); at != std::string::npos; at = s.find(bare))
    s.replace(at, bare.size(), ".");
  return s;
}

}  // namespace grasplab::trials
