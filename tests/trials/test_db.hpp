// A real SQLite database in a fresh temporary directory, removed afterwards.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <memory>
#include <string>

#include "grasplab/storage/store.hpp"

namespace grasplab::trials::testing {

struct TempDb {
  std::filesystem::path dir;
  std::string path;
  std::unique_ptr<storage::Store> store;
  TempDb() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "grasplab_trials_XXXXXX").string();
    if (mkdtemp(tmpl.data())) dir = tmpl;
    path = (dir / "lab.db").string();
    auto s = storage::open_store("sqlite:" + path);
    if (!s) {
      ADD_FAILURE() << s.error().to_string();
      return;
    }
    store = std::move(s).value();
  }
  ~TempDb() {
    store.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

}  // namespace grasplab::trials::testing
