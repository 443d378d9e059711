#include "cli_serve.hpp"

#include <signal.h>
#include <termios.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>

#include "grasplab/server/app.hpp"
#include "grasplab/server/config.hpp"
#include "grasplab/server/http_server.hpp"
#include "grasplab/storage/admin.hpp"
#include "grasplab/storage/pg_store.hpp"

namespace grasplab::cli {

using namespace grasplab::server;

namespace {

void serve_usage(std::FILE* out) {
  std::fprintf(out,
               "usage: grasplab serve [options]\n"
               "\n"
               "Runs the HTTP server (JSON API, web pages, accounts, studies).\n"
               "\n"
               "options (flags override the config file):\n"
               "  --config FILE          JSON configuration (keys: see docs/api.md)\n"
               "  --db LOCATION          SQLite file (sqlite:PATH or PATH) or PostgreSQL URL\n"
               "                         (postgresql://user@host:port/db; password from\n"
               "                         PGPASSFILE/PGPASSWORD); created and migrated\n"
               "  --listen ADDR:PORT     address to bind (default 127.0.0.1:8080; port 0 = any)\n"
               "  --web-root DIR         static files to serve (the web pages)\n"
               "  --tls-cert FILE        PEM certificate chain: serve HTTPS\n"
               "  --tls-key FILE         PEM private key of the certificate\n"
               "  --io-threads N         I/O threads (default 2)\n"
               "  --handler-threads N    request handler threads (default 4)\n"
               "  --allowed-origin URL   origin allowed on state-changing requests (repeatable;\n"
               "                         default: the request's own Host)\n"
               "  --kdf LEVEL            password hashing cost: interactive (default) | moderate\n"
               "  --secure-cookies       mark cookies Secure (behind a TLS proxy)\n"
               "  --trusted-proxy ADDR   believe X-Forwarded-For/-Proto from this address or\n"
               "                         CIDR range (repeatable; e.g. nginx on 127.0.0.1)\n"
               "  --no-registration      disable self-registration\n"
               "  --sim-speed X          simulated seconds per wall second (0.1 .. 50; default 1)\n"
               "  --stream-fps MIN:MAX   participants' camera frame rate range of the stream\n"
               "                         adaptation (1..30; default 10:30)\n"
               "  --stream-quality MIN:MAX  its JPEG quality range (10..95; default 20:75)\n"
               "  --no-stream-adapt      send camera frames as the page asks, unadapted\n"
               "  --no-live              no environments and no /ws (HTTP API only)\n"
               "  -h, --help             this text\n");
}

void admin_usage(std::FILE* out) {
  std::fprintf(out,
               "usage: grasplab admin create-user --db DB --email EMAIL [--username NAME]\n"
               "                                  [--role participant|researcher|admin]\n"
               "       grasplab admin migrate --db DB\n"
               "       grasplab admin status --db DB\n"
               "       grasplab admin copy --from sqlite:lab.db --to postgresql://user@host/db\n"
               "\n"
               "DB: a SQLite file (sqlite:PATH or PATH) or a PostgreSQL URL\n"
               "(postgresql://user@host:port/dbname; the password only from PGPASSFILE,\n"
               "PGPASSWORD or peer authentication, never in the URL).\n"
               "\n"
               "create-user: creates an account directly in the database (e.g. the first\n"
               "admin). The password is read from standard input (one line), or prompted\n"
               "for twice without echo when standard input is a terminal. There is no\n"
               "default password.\n"
               "migrate: applies pending schema migrations (serve does this at start).\n"
               "status: schema version and row counts per table, without migrating.\n"
               "copy: moves a whole SQLite lab into an empty PostgreSQL database (ids,\n"
               "blobs, every table), then verifies the row counts.\n");
}

// Value of a flag that takes one argument, or nullptr with a message.
const char* flag_value(int& i, int argc, char** argv) {
  if (i + 1 >= argc) {
    std::fprintf(stderr, "grasplab: %s needs a value\n", argv[i]);
    return nullptr;
  }
  return argv[++i];
}

bool parse_int(const char* s, int lo, int hi, int& out) {
  try {
    std::size_t pos = 0;
    const long v = std::stol(s, &pos);
    if (s[pos] != '\0' || v < lo || v > hi) return false;
    out = static_cast<int>(v);
    return true;
  } catch (...) {
    return false;
  }
}

std::string read_password(bool& ok) {
  ok = false;
  std::string pw;
  if (isatty(STDIN_FILENO)) {
    termios old{};
    tcgetattr(STDIN_FILENO, &old);
    termios quiet = old;
    quiet.c_lflag &= ~static_cast<tcflag_t>(ECHO);
    auto ask = [&](const char* prompt) {
      std::fprintf(stderr, "%s", prompt);
      std::fflush(stderr);
      tcsetattr(STDIN_FILENO, TCSANOW, &quiet);
      std::string s;
      std::getline(std::cin, s);
      tcsetattr(STDIN_FILENO, TCSANOW, &old);
      std::fprintf(stderr, "\n");
      return s;
    };
    pw = ask("password: ");
    if (ask("repeat password: ") != pw) {
      std::fprintf(stderr, "grasplab: passwords do not match\n");
      return {};
    }
  } else {
    if (!std::getline(std::cin, pw)) {
      std::fprintf(stderr, "grasplab: no password on standard input\n");
      return {};
    }
  }
  if (!pw.empty() && pw.back() == '\r') pw.pop_back();
  ok = true;
  return pw;
}

}  // namespace

int run_serve_command(int argc, char** argv, const LiveAttach& attach) {
  ServeConfig cfg;
  cfg.http.port = 8080;
  cfg.http.handler_threads = 4;
  cfg.http.upload_paths = App::upload_paths();
  std::string config_file;
  // the config file first, so that flags override it
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "-h") == 0 || std::strcmp(argv[i], "--help") == 0) {
      serve_usage(stdout);
      return 0;
    }
    if (std::strcmp(argv[i], "--config") == 0 && i + 1 < argc) config_file = argv[i + 1];
  }
  if (!config_file.empty()) {
    if (auto st = load_config_file(config_file, cfg); !st) {
      std::fprintf(stderr, "grasplab serve: %s\n", st.error().to_string().c_str());
      return 2;
    }
  }
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const char* v = nullptr;
    auto need = [&]() { return (v = flag_value(i, argc, argv)) != nullptr; };
    if (a == "--config") {
      if (!need()) return 2;
    } else if (a == "--db") {
      if (!need()) return 2;
      cfg.app.db_path = v;
    } else if (a == "--listen") {
      if (!need()) return 2;
      if (auto st = parse_listen(v, cfg.http); !st) {
        std::fprintf(stderr, "grasplab serve: %s\n", st.error().to_string().c_str());
        return 2;
      }
    } else if (a == "--web-root") {
      if (!need()) return 2;
      cfg.app.web_root = v;
    } else if (a == "--tls-cert") {
      if (!need()) return 2;
      cfg.http.tls_cert_file = v;
    } else if (a == "--tls-key") {
      if (!need()) return 2;
      cfg.http.tls_key_file = v;
    } else if (a == "--io-threads" || a == "--handler-threads") {
      if (!need()) return 2;
      int& dst = a == "--io-threads" ? cfg.http.io_threads : cfg.http.handler_threads;
      if (!parse_int(v, 1, a == "--io-threads" ? 64 : 256, dst)) {
        std::fprintf(stderr, "grasplab serve: %s must be a positive integer\n", a.c_str());
        return 2;
      }
    } else if (a == "--allowed-origin") {
      if (!need()) return 2;
      cfg.app.allowed_origins.push_back(v);
    } else if (a == "--kdf") {
      if (!need()) return 2;
      auto k = parse_kdf_strength(v);
      if (!k) {
        std::fprintf(stderr, "grasplab serve: %s\n", k.error().to_string().c_str());
        return 2;
      }
      cfg.app.kdf = *k;
    } else if (a == "--secure-cookies") {
      cfg.app.secure_cookies = true;
    } else if (a == "--trusted-proxy") {
      if (!need()) return 2;
      auto r = parse_ip_range(v);
      if (!r) {
        std::fprintf(stderr, "grasplab serve: --trusted-proxy: %s\n", r.error().message.c_str());
        return 2;
      }
      if (cfg.http.trusted_proxies.size() >= 256) {
        std::fprintf(stderr, "grasplab serve: at most 256 --trusted-proxy ranges\n");
        return 2;
      }
      cfg.http.trusted_proxies.push_back(*r);
    } else if (a == "--no-registration") {
      cfg.app.registration_open = false;
    } else if (a == "--no-live") {
      cfg.live = false;
    } else if (a == "--stream-fps" || a == "--stream-quality") {
      if (!need()) return 2;
      const bool fps = a == "--stream-fps";
      const int lo_limit = fps ? 1 : 10, hi_limit = fps ? 30 : 95;
      int lo = 0, hi = 0;
      char tail = 0;
      if (std::sscanf(v, "%d:%d%c", &lo, &hi, &tail) != 2 || lo < lo_limit || hi > hi_limit ||
          lo > hi) {
        std::fprintf(stderr, "grasplab serve: %s must be MIN:MAX with %d <= MIN <= MAX <= %d\n",
                     a.c_str(), lo_limit, hi_limit);
        return 2;
      }
      (fps ? cfg.stream_min_fps : cfg.stream_min_quality) = lo;
      (fps ? cfg.stream_max_fps : cfg.stream_max_quality) = hi;
    } else if (a == "--no-stream-adapt") {
      cfg.stream_adapt = false;
    } else if (a == "--sim-speed") {
      if (!need()) return 2;
      char* end = nullptr;
      const double x = std::strtod(v, &end);
      if (end == v || *end != '\0' || !(x >= 0.1 && x <= 50)) {
        std::fprintf(stderr, "grasplab serve: --sim-speed must be a number in 0.1 .. 50\n");
        return 2;
      }
      cfg.sim_speed = x;
    } else {
      std::fprintf(stderr, "grasplab serve: unknown option '%s'\n\n", a.c_str());
      serve_usage(stderr);
      return 2;
    }
  }
  if (cfg.app.db_path.empty()) {
    std::fprintf(stderr, "grasplab serve: --db FILE is required\n");
    return 2;
  }
  // handlers waiting for password hashing never take the whole pool: at
  // least two more handler threads than can wait for it
  cfg.http.handler_threads =
      std::max(cfg.http.handler_threads, hashing_handler_threads(cfg.app) + 2);
  cfg.app.db_connections = std::max(cfg.app.db_connections, cfg.http.handler_threads);
  if (cfg.app.db_connections > 64) cfg.app.db_connections = 64;

  // block the stop signals in every thread; the main thread waits for them
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  auto app = App::create(cfg.app);
  if (!app) {
    std::fprintf(stderr, "grasplab serve: %s\n", app.error().to_string().c_str());
    return 1;
  }
  App* raw = app->get();
  HttpServer server(
      cfg.http, [raw](const HttpRequest& r) { return raw->handle(r); }, &raw->metrics());
  std::shared_ptr<void> live;
  if (cfg.live && attach) {
    auto handle = attach(*raw, server, cfg);
    if (!handle) {
      std::fprintf(stderr, "grasplab serve: live lab: %s\n", handle.error().to_string().c_str());
      return 1;
    }
    live = std::move(*handle);
  }
  auto port = server.start();
  if (!port) {
    std::fprintf(stderr, "grasplab serve: %s\n", port.error().to_string().c_str());
    return 1;
  }
  std::printf("grasplab: listening on %s://%s:%u\n", server.tls() ? "https" : "http",
              cfg.http.address.c_str(), static_cast<unsigned>(*port));
  std::fflush(stdout);
  int sig = 0;
  sigwait(&sigs, &sig);
  std::fprintf(stderr, "grasplab: signal %d, stopping\n", sig);
  server.stop();
  live.reset();  // ends live sessions, saves the scenes, stops the workers
  return 0;
}

namespace {

// grasplab admin migrate|status|copy: option parsing; the work is in
// storage/admin.hpp. Locations are printed redacted (no password).
int run_db_task(int argc, char** argv) {
  const std::string task = argv[1];
  std::string db, from, to;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      admin_usage(stdout);
      return 0;
    }
    const char* v = flag_value(i, argc, argv);
    if (!v) return 2;
    if (a == "--db" && task != "copy")
      db = v;
    else if (a == "--from" && task == "copy")
      from = v;
    else if (a == "--to" && task == "copy")
      to = v;
    else {
      std::fprintf(stderr, "grasplab admin %s: unknown option '%s'\n", task.c_str(), a.c_str());
      return 2;
    }
  }
  if (task == "copy") {
    if (from.empty() || to.empty()) {
      std::fprintf(stderr, "grasplab admin copy: --from and --to are required\n");
      return 2;
    }
    std::printf("copying %s -> %s\n", storage::redact_location(from).c_str(),
                storage::redact_location(to).c_str());
    auto r = storage::copy_store(from, to, [](const std::string& t, std::int64_t n) {
      std::printf("  %-28s %lld rows\n", t.c_str(), static_cast<long long>(n));
      std::fflush(stdout);
    });
    if (!r) {
      std::fprintf(stderr, "grasplab admin copy: %s\n", r.error().to_string().c_str());
      return 1;
    }
    std::printf("copy verified: every table has the same row count in both databases\n");
    return 0;
  }
  if (db.empty()) {
    std::fprintf(stderr, "grasplab admin %s: --db is required\n", task.c_str());
    return 2;
  }
  if (task == "migrate") {
    auto v = storage::migrate_store(db);
    if (!v) {
      std::fprintf(stderr, "grasplab admin migrate: %s\n", v.error().to_string().c_str());
      return 1;
    }
    std::printf("%s: schema version %d\n", storage::redact_location(db).c_str(), *v);
    return 0;
  }
  auto st = storage::store_status(db);
  if (!st) {
    std::fprintf(stderr, "grasplab admin status: %s\n", st.error().to_string().c_str());
    return 1;
  }
  std::printf("database: %s (%s)\n", storage::redact_location(db).c_str(), st->backend.c_str());
  std::printf("schema version: %d (this grasplab: %d%s)\n", st->schema_version, st->known_version,
              st->schema_version < st->known_version ? "; run grasplab admin migrate" : "");
  for (const auto& c : st->counts)
    std::printf("  %-28s %lld\n", c.table.c_str(), static_cast<long long>(c.rows));
  return 0;
}

}  // namespace

int run_admin_command(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "-h") == 0 || std::strcmp(argv[1], "--help") == 0) {
    admin_usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string task = argv[1];
  if (task == "migrate" || task == "status" || task == "copy") return run_db_task(argc, argv);
  if (std::strcmp(argv[1], "create-user") != 0) {
    std::fprintf(stderr, "grasplab admin: unknown task '%s'\n\n", argv[1]);
    admin_usage(stderr);
    return 2;
  }
  std::string db, email, username, role = "participant";
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      admin_usage(stdout);
      return 0;
    }
    const char* v = flag_value(i, argc, argv);
    if (!v) return 2;
    if (a == "--db")
      db = v;
    else if (a == "--email")
      email = v;
    else if (a == "--username")
      username = v;
    else if (a == "--role")
      role = v;
    else {
      std::fprintf(stderr, "grasplab admin create-user: unknown option '%s'\n", a.c_str());
      return 2;
    }
  }
  if (db.empty() || email.empty()) {
    std::fprintf(stderr, "grasplab admin create-user: --db and --email are required\n");
    return 2;
  }
  if (username.empty()) username = email;
  bool ok = false;
  const std::string password = read_password(ok);
  if (!ok) return 2;
  auto id = create_user_in_db(db, username, email, role, password, KdfStrength::interactive);
  if (!id) {
    std::fprintf(stderr, "grasplab admin create-user: %s\n", id.error().to_string().c_str());
    return 1;
  }
  std::printf("created user %lld (%s, %s)\n", static_cast<long long>(*id), username.c_str(),
              role.c_str());
  return 0;
}

}  // namespace grasplab::cli
