#include "pg_test_cluster.hpp"

#include <fcntl.h>
#include <libpq-fe.h>
#include <pwd.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

namespace grasplab::storage::testing {
namespace {

namespace fs = std::filesystem;

bool g_fsync = false;

std::string pg_bin_dir() {
  if (const char* e = std::getenv("GRASPLAB_PG_BIN"); e && *e) return e;
  return "/usr/lib/postgresql/15/bin";
}

// Runs argv (as `user` when we are root) and waits; true on exit code 0.
bool run(const std::vector<std::string>& argv, const std::string& log) {
  std::vector<std::string> full;
  if (geteuid() == 0) {
    full = {"/usr/sbin/runuser", "-u", "nobody", "--"};
  }
  full.insert(full.end(), argv.begin(), argv.end());
  std::fflush(nullptr);  // or the child's freopen repeats our buffered output
  const pid_t pid = fork();
  if (pid < 0) return false;
  if (pid == 0) {
    std::vector<char*> args;
    for (auto& a : full) args.push_back(a.data());
    args.push_back(nullptr);
    FILE* f = std::freopen(log.c_str(), "a", stdout);
    (void)f;
    dup2(STDOUT_FILENO, STDERR_FILENO);
    execv(args[0], args.data());
    _exit(127);
  }
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return false;
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

class Cluster {
 public:
  bool start(std::string* error) {
    const std::string bin = pg_bin_dir();
    if (!fs::exists(bin + "/initdb") || !fs::exists(bin + "/pg_ctl")) {
      *error = "PostgreSQL 15 binaries not found in " + bin +
               " (install them with deploy/install-deps.sh: Debian package postgresql, or set "
               "GRASPLAB_PG_BIN; GRASPLAB_SKIP_PG=1 skips the PostgreSQL tests)";
      return false;
    }
    std::string tmpl = (fs::temp_directory_path() / "grasplab_pg_XXXXXX").string();
    if (!mkdtemp(tmpl.data())) {
      *error = "mkdtemp failed";
      return false;
    }
    dir_ = tmpl;
    if (geteuid() == 0) {
      const passwd* pw = getpwnam("nobody");
      if (!pw || chown(dir_.c_str(), pw->pw_uid, pw->pw_gid) != 0) {
        *error = "cannot hand " + dir_ + " to user nobody";
        return false;
      }
    }
    log_ = dir_ + "/server.log";
    // initdb once per machine into a template (under a file lock: test
    // processes start in parallel), then each process copies it: initdb
    // takes seconds on a loaded machine, a copy a fraction of one.
    std::string tpl;
    if (!make_template(bin, &tpl, error)) return false;
    if (!run({"/bin/cp", "-a", tpl, dir_ + "/data"}, dir_ + "/initdb.log")) {
      *error = "copying the initdb template " + tpl + " failed; see " + dir_ + "/initdb.log";
      return false;
    }
    // Unix socket in the temp dir only; fsync off (a test cluster: the
    // durability of PostgreSQL itself is not under test, ours is).
    const std::string opts = "-k " + dir_ +
                             " -c listen_addresses='' -c fsync=" + (g_fsync ? "on" : "off") +
                             " -c max_connections=200 -c shared_buffers=32MB";
    if (!run({bin + "/pg_ctl", "-D", dir_ + "/data", "-o", opts, "-l", log_, "-w", "-t", "120",
              "start"},
             dir_ + "/pg_ctl.log")) {
      *error = "pg_ctl start failed; see " + log_;
      return false;
    }
    started_ = true;
    return true;
  }

  void stop() {
    if (started_)
      run({pg_bin_dir() + "/pg_ctl", "-D", dir_ + "/data", "-m", "immediate", "-w", "stop"},
          dir_ + "/pg_ctl.log");
    started_ = false;
    std::error_code ec;
    if (!dir_.empty()) fs::remove_all(dir_, ec);
    dir_.clear();
  }

  // The initdb'd template data directory (made once, reused).
  static bool make_template(const std::string& bin, std::string* path, std::string* error) {
    const std::string root =
        (fs::temp_directory_path() / ("grasplab_pg15_template_" + std::to_string(geteuid())))
            .string();
    *path = root + "/data";
    std::error_code ec;
    fs::create_directories(root, ec);
    const int lock = open((root + ".lock").c_str(), O_CREAT | O_RDWR, 0600);
    if (lock < 0 || flock(lock, LOCK_EX) != 0) {
      *error = "cannot lock " + root + ".lock";
      if (lock >= 0) close(lock);
      return false;
    }
    bool ok = fs::exists(root + "/ready");
    if (!ok) {
      fs::remove_all(*path, ec);
      if (geteuid() == 0) {
        const passwd* pw = getpwnam("nobody");
        if (!pw || chown(root.c_str(), pw->pw_uid, pw->pw_gid) != 0) {
          *error = "cannot hand " + root + " to user nobody";
          close(lock);
          return false;
        }
      }
      ok = run({bin + "/initdb", "-D", *path, "-A", "trust", "-U", "grasplab", "--no-sync", "-E",
                "UTF8", "--locale=C.UTF-8"},
               root + ".initdb.log");
      if (ok) {
        FILE* f = std::fopen((root + "/ready").c_str(), "w");
        if (f) std::fclose(f);
      } else {
        *error = "initdb failed; see " + root + ".initdb.log";
      }
    }
    close(lock);
    return ok;
  }

  std::string url(const std::string& db) const {
    return "postgresql://grasplab@/" + db + "?host=" + dir_ + "&port=5432";
  }
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_, log_;
  bool started_ = false;
};

std::mutex g_mu;
Cluster* g_cluster = nullptr;
std::string g_error;
bool g_tried = false;
std::atomic<int> g_next_db{0};

Cluster* cluster(std::string* error) {
  std::lock_guard lock(g_mu);
  if (!g_tried) {
    g_tried = true;
    auto* c = new Cluster;
    if (c->start(&g_error)) {
      g_cluster = c;
    } else {
      c->stop();
      delete c;
    }
  }
  if (!g_cluster) *error = g_error;
  return g_cluster;
}

class ClusterEnvironment : public ::testing::Environment {
 public:
  void TearDown() override {
    std::lock_guard lock(g_mu);
    if (g_cluster) g_cluster->stop();
  }
};

::testing::Environment* const g_env = ::testing::AddGlobalTestEnvironment(new ClusterEnvironment);

}  // namespace

void stop_pg_cluster() {
  std::lock_guard lock(g_mu);
  if (g_cluster) g_cluster->stop();
}

void set_pg_cluster_fsync(bool on) {
  g_fsync = on;
}

bool skip_pg() {
  const char* e = std::getenv("GRASPLAB_SKIP_PG");
  return e && std::string(e) == "1";
}

bool pg_exec(const std::string& url, const std::string& sql, std::string* error) {
  PGconn* c = PQconnectdb(url.c_str());
  bool ok = PQstatus(c) == CONNECTION_OK;
  if (!ok && error) *error = PQerrorMessage(c);
  if (ok) {
    PGresult* r = PQexec(c, sql.c_str());
    const auto st = PQresultStatus(r);
    ok = st == PGRES_COMMAND_OK || st == PGRES_TUPLES_OK;
    if (!ok && error) *error = PQresultErrorMessage(r);
    PQclear(r);
  }
  PQfinish(c);
  return ok;
}

std::string new_pg_database(std::string* error) {
  Cluster* c = cluster(error);
  if (!c) return {};
  const std::string name =
      "t" + std::to_string(getpid()) + "_" + std::to_string(g_next_db.fetch_add(1));
  if (!pg_exec(c->url("postgres"), "CREATE DATABASE " + name, error)) return {};
  return c->url(name);
}

std::string pg_socket_dir() {
  std::string error;
  Cluster* c = cluster(&error);
  return c ? c->dir() : std::string();
}

}  // namespace grasplab::storage::testing
