// A throwaway PostgreSQL 15 cluster for the storage tests: initdb into a
// temporary directory, postgres on a unix socket in that directory only (no
// TCP), one cluster per test process (started at first use, stopped by a
// GoogleTest global environment), a fresh database per test. Run as root
// (CI), initdb/postgres run as the unprivileged user `nobody`. initdb runs
// once per machine into $TMPDIR/grasplab_pg15_template_<uid>/data; each
// test process copies that into its own temporary directory.
//
// Binaries: $GRASPLAB_PG_BIN, else /usr/lib/postgresql/15/bin. Missing
// binaries fail the PostgreSQL tests with a message saying how to install
// them (deploy/install-deps.sh); GRASPLAB_SKIP_PG=1 skips them instead (for
// a developer machine without PostgreSQL).
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "grasplab/storage/store.hpp"

namespace grasplab::storage::testing {

// Before the first use: run the cluster with fsync on (benchmarks; tests
// run with fsync off, PostgreSQL's own durability is not under test).
void set_pg_cluster_fsync(bool on);

// Stops the cluster (the GoogleTest environment does this for tests).
void stop_pg_cluster();

// true when GRASPLAB_SKIP_PG=1.
bool skip_pg();

// Creates a new empty database in the test cluster (starting the cluster
// at first use) and returns its URL, or "" with *error set.
std::string new_pg_database(std::string* error);

// Runs SQL on the database of url outside any Store; true when it succeeded
// (*error gets the server's message otherwise).
bool pg_exec(const std::string& url, const std::string& sql, std::string* error = nullptr);

// The cluster's socket directory (for URL tests).
std::string pg_socket_dir();

enum class Backend { sqlite, postgresql };

inline std::string backend_name(const ::testing::TestParamInfo<Backend>& info) {
  return info.param == Backend::sqlite ? "sqlite" : "postgresql";
}

// In a test's SetUp: GTEST_SKIP / FAIL for an unavailable PostgreSQL.
#define GL_REQUIRE_PG(backend)                                            \
  do {                                                                    \
    if ((backend) == ::grasplab::storage::testing::Backend::postgresql && \
        ::grasplab::storage::testing::skip_pg())                          \
      GTEST_SKIP() << "GRASPLAB_SKIP_PG=1: PostgreSQL tests skipped";     \
  } while (0)

}  // namespace grasplab::storage::testing
