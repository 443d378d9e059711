#include "grasplab/bots/lab_host.hpp"

#include <stdlib.h>

#include <cstdio>
#include <filesystem>
#include <random>

#include "grasplab/bots/load.hpp"
#include "grasplab/lab/lab_server.hpp"
#include "grasplab/lab/live_lab.hpp"
#include "grasplab/live/environment_worker.hpp"
#include "grasplab/server/app.hpp"

namespace grasplab::bots {

struct LabHost::Impl {
  std::unique_ptr<lab::LabServer> server;
};

namespace {

std::string random_text(std::size_t n) {
  static const char kAlphabet[] = "abcdefghijkmnopqrstuvwxyz23456789";
  std::random_device rd;
  std::uniform_int_distribution<std::size_t> pick(0, sizeof(kAlphabet) - 2);
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s.push_back(kAlphabet[pick(rd)]);
  return s;
}

}  // namespace

Result<std::unique_ptr<LabHost>> LabHost::start(LabHostOptions options) {
  std::unique_ptr<LabHost> host(new LabHost());
  host->impl_ = std::make_unique<Impl>();
  if (options.db_path.empty()) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "grasplab_bots_XXXXXX").string();
    if (!mkdtemp(tmpl.data())) return make_error("io_error", "cannot create a temp directory");
    host->temp_dir_ = tmpl;
    options.db_path = (std::filesystem::path(tmpl) / "lab.db").string();
  }
  host->db_path_ = options.db_path;
  host->username_ = "bot-researcher-" + random_text(6);
  host->password_ = random_text(20);
  Result<std::int64_t> user =
      server::create_user_in_db(host->db_path_, host->username_, host->username_ + "@bots.local",
                                "researcher", host->password_, server::KdfStrength::min);
  if (!user) return user.error();
  lab::LabServerOptions lo;
  lo.db_path = host->db_path_;
  lo.sim_speed = options.sim_speed;
  lo.db_sync_full = options.db_sync_full;
  lo.time_remaining_interval_ms = options.time_remaining_interval_ms;
  lo.log = options.log ? options.log : [](const std::string&) {};
  Result<std::unique_ptr<lab::LabServer>> s = lab::LabServer::start(lo);
  if (!s) return s.error();
  host->impl_->server = std::move(*s);
  return host;
}

LabHost::~LabHost() {
  if (impl_ && impl_->server) impl_->server->stop();
  if (impl_) impl_->server.reset();
  if (!temp_dir_.empty()) {
    std::error_code ec;
    std::filesystem::remove_all(temp_dir_, ec);
  }
}

std::string LabHost::server_note() {
  lab::LiveLab& live = impl_->server->live();
  std::string out;
  char buf[400];
  const std::vector<live::ResponseTiming> t = live.take_response_timings();
  if (!t.empty()) {
    auto pct = [&](auto field) {
      std::vector<double> v;
      for (const live::ResponseTiming& r : t) v.push_back(field(r));
      return std::make_pair(percentile(v, 0.5), percentile(v, 0.95));
    };
    const auto total = pct([](const live::ResponseTiming& r) { return r.total_ms(); });
    const auto q = pct([](const live::ResponseTiming& r) { return r.queued_ms; });
    const auto turn = pct([](const live::ResponseTiming& r) { return r.turn_ms; });
    const auto render = pct([](const live::ResponseTiming& r) { return r.render_ms; });
    std::snprintf(buf, sizeof buf,
                  "     server side of %zu responses, p50/p95 ms: command -> frame published "
                  "%.1f/%.1f = queued %.1f/%.1f + turn %.1f/%.1f + render %.1f/%.1f",
                  t.size(), total.first, total.second, q.first, q.second, turn.first, turn.second,
                  render.first, render.second);
    out += buf;
  }
  return out;
}

Endpoint LabHost::endpoint() const {
  return Endpoint{"127.0.0.1", impl_->server->port()};
}

}  // namespace grasplab::bots
