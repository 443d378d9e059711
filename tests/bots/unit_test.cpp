// The bot's parts that need no server: loopback-only URLs, marker paths, the
// objects and grasps it derives from a cloud frame, table sections, labels.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <random>
#include <set>

#include "grasplab/bots/bot.hpp"
#include "grasplab/bots/endpoint.hpp"
#include "grasplab/bots/load.hpp"
#include "grasplab/bots/motion.hpp"
#include "grasplab/bots/ws_client.hpp"
#include "grasplab/live/binary_frames.hpp"

namespace grasplab::bots {
namespace {

TEST(Endpoint, AcceptsLoopbackUrlsOnly) {
  Result<Endpoint> e = parse_loopback_url("http://127.0.0.1:8080");
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->host, "127.0.0.1");
  EXPECT_EQ(e->port, 8080);
  EXPECT_EQ(e->origin(), "http://127.0.0.1:8080");
  EXPECT_TRUE(parse_loopback_url("ws://127.3.2.1:9/").ok());
  EXPECT_TRUE(parse_loopback_url("localhost:1234").ok());
  Result<Endpoint> v6 = parse_loopback_url("http://[::1]:5000");
  ASSERT_TRUE(v6.ok());
  EXPECT_EQ(v6->host, "::1");
  EXPECT_EQ(v6->host_port(), "[::1]:5000");

  for (const char* bad : {"http://10.0.0.1:80", "http://example.org:80", "http://128.0.0.1:80",
                          "http://127.0.0.1.evil.org:80", "http://0.0.0.0:80", "http://[::2]:80",
                          "http://127.0.0.1@10.0.0.1:80", "http://192.168.1.1:8080"}) {
    Result<Endpoint> r = parse_loopback_url(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().field, "url") << bad;
  }
  Result<Endpoint> r = parse_loopback_url("http://10.1.2.3:80");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("loopback"), std::string::npos);
  // scheme, port and path rules
  EXPECT_FALSE(parse_loopback_url("https://127.0.0.1:443").ok());
  EXPECT_FALSE(parse_loopback_url("http://127.0.0.1").ok());
  EXPECT_FALSE(parse_loopback_url("http://127.0.0.1:0").ok());
  EXPECT_FALSE(parse_loopback_url("http://127.0.0.1:70000").ok());
  EXPECT_FALSE(parse_loopback_url("http://127.0.0.1:80/api").ok());
  EXPECT_FALSE(parse_loopback_url("").ok());
}

TEST(WsClient, RefusesToConnectAnywhereButLoopback) {
  WsOptions o;
  o.endpoint = {"10.0.0.1", 80};
  Result<std::unique_ptr<WsClient>> c = WsClient::connect(o);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().code, "invalid_argument");
  o.endpoint = {"example.org", 80};
  EXPECT_FALSE(WsClient::connect(o).ok());
}

TEST(WsClient, ConnectingToAClosedLoopbackPortFailsWithAnError) {
  // a port nobody listens on (bind, read the port, close)
  WsOptions o;
  o.endpoint = {"127.0.0.1", 1};
  o.connect_timeout_ms = 2000;
  Result<std::unique_ptr<WsClient>> c = WsClient::connect(o);
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(c.error().code == "io_error" || c.error().code == "timeout") << c.error().to_string();
}

TEST(MarkerPath, SmallSmoothStepsEndingAtTheTarget) {
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity();
  a.translation() = Eigen::Vector3d(0.3, -0.5, 1.2);
  Eigen::Isometry3d b = Eigen::Isometry3d::Identity();
  b.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  b.translation() = Eigen::Vector3d(0.6, -0.1, 0.85);
  const double step = 0.02, step_rad = 0.2;
  std::vector<Eigen::Isometry3d> path = marker_path(a, b, step, step_rad);
  ASSERT_GE(path.size(), 10u);
  EXPECT_TRUE(path.back().isApprox(b, 1e-9));
  Eigen::Isometry3d prev = a;
  double first = 0, middle = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double d = (path[i].translation() - prev.translation()).norm();
    const double r =
        Eigen::Quaterniond(prev.linear()).angularDistance(Eigen::Quaterniond(path[i].linear()));
    EXPECT_LE(d, step + 1e-9) << i;
    EXPECT_LE(r, step_rad + 1e-9) << i;
    if (i == 0) first = d;
    if (i == path.size() / 2) middle = d;
    prev = path[i];
  }
  // slow start, faster in the middle (minimum-jerk profile)
  EXPECT_LT(first, 0.3 * middle);
  // bounded length
  EXPECT_LE(marker_path(a, b, 1e-6, 1e-6, 50).size(), 50u);
  EXPECT_EQ(marker_path(a, a, 0.01, 0.1).size(), 1u);
}

TEST(Table, SectionsMatchTheLabsLayout) {
  // row 0 near the robot, column 0 on its right
  EXPECT_EQ(table_section_at(0.35, -0.5), 0);
  EXPECT_EQ(table_section_at(0.35, 0.0), 1);
  EXPECT_EQ(table_section_at(0.35, 0.5), 2);
  EXPECT_EQ(table_section_at(0.85, -0.5), 3);
  EXPECT_EQ(table_section_at(0.85, 0.5), 5);
  EXPECT_EQ(table_section_at(0.2, 0.0), -1);
  EXPECT_EQ(table_section_at(0.5, 0.7), -1);
  for (int k = 0; k < kTableSections; ++k) {
    const Eigen::Vector2d c = table_section_bounds(k).centre();
    EXPECT_EQ(table_section_at(c.x(), c.y()), k);
  }
}

// A box of w x d x h on the table centred at (x, y), as a head camera sees
// it: its top and the face towards the robot, 5 mm point spacing.
std::vector<ColoredPoint> box_view(double x, double y, double w, double d, double h) {
  std::vector<ColoredPoint> pts;
  const double top = kTableTopZ + h;
  for (double u = -w / 2; u <= w / 2; u += 0.005)
    for (double v = -d / 2; v <= d / 2; v += 0.005)
      pts.push_back({static_cast<float>(x + u), static_cast<float>(y + v), static_cast<float>(top),
                     200, 40, 40});
  for (double v = -d / 2; v <= d / 2; v += 0.005)
    for (double z = kTableTopZ + 0.005; z <= top; z += 0.005)
      pts.push_back({static_cast<float>(x - w / 2), static_cast<float>(y + v),
                     static_cast<float>(z), 180, 30, 30});
  return pts;
}

TEST(SeenObjects, DecodedFromACloudFrameLikeTheServerSendsIt) {
  live::FrameObject a;
  a.id = 3;
  a.points = box_view(0.55, -0.2, 0.05, 0.12, 0.06);
  live::FrameObject tiny;
  tiny.id = 4;
  tiny.points = {{0.6f, 0.1f, 0.71f, 0, 0, 0}};
  live::FrameObject off_table;
  off_table.id = 5;
  off_table.points = box_view(1.2, 0.0, 0.05, 0.05, 0.05);
  live::FrameHeader h;
  h.kind = live::FrameKind::kObjectClouds;
  h.sequence = 1;
  const std::vector<std::uint8_t> bytes = live::encode_cloud_frame(h, {a, tiny, off_table});
  Result<std::vector<live::FrameObject>> decoded = live::decode_cloud_frame(bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.error().to_string();
  std::vector<SeenObject> seen = seen_objects(*decoded);
  ASSERT_EQ(seen.size(), 1u);  // the single point and the object off the table are ignored
  EXPECT_EQ(seen[0].index, 0u);
  EXPECT_NEAR(seen[0].centroid.x(), 0.55, 0.03);
  EXPECT_NEAR(seen[0].centroid.y(), -0.2, 0.01);
  // millimetre quantisation on the wire
  EXPECT_NEAR(seen[0].max.z(), kTableTopZ + 0.06, 0.0015);
}

TEST(PlanCandidates, TopDownGraspAcrossTheNarrowSideFromTheCloudAlone) {
  SeenObject o;
  live::FrameObject f;
  f.points = box_view(0.55, -0.2, 0.04, 0.14, 0.07);  // narrow along x
  std::vector<SeenObject> seen = seen_objects({f});
  ASSERT_EQ(seen.size(), 1u);
  Result<std::vector<GraspCandidate>> c = plan_candidates(seen[0]);
  ASSERT_TRUE(c.ok()) << c.error().to_string();
  ASSERT_FALSE(c->empty());
  const GraspCandidate& best = c->front();
  EXPECT_EQ(best.arm, "right");  // the object is on the robot's right
  EXPECT_EQ(best.tilt, 0.0);
  // closing direction (tool y) across the 4 cm side, i.e. along x
  const Eigen::Vector3d closing = best.grasp.linear().col(1);
  EXPECT_GT(std::abs(closing.x()), 0.9) << closing.transpose();
  EXPECT_LT(best.width, 0.06);
  EXPECT_NEAR(best.grasp.translation().y(), -0.2, 0.02);
  // scores descend; tilted variants come later
  for (std::size_t i = 1; i < c->size(); ++i) EXPECT_GE((*c)[i - 1].score, (*c)[i].score);
  bool tilted = false;
  for (const GraspCandidate& g : *c) tilted = tilted || g.tilt > 0;
  EXPECT_TRUE(tilted);

  // an object wider than the open gripper in every direction has no grasp
  live::FrameObject wide;
  wide.points = box_view(0.6, 0.1, 0.2, 0.2, 0.03);
  std::vector<SeenObject> w = seen_objects({wide});
  ASSERT_EQ(w.size(), 1u);
  Result<std::vector<GraspCandidate>> none = plan_candidates(w[0]);
  if (none.ok()) {
    for (const GraspCandidate& g : *none) EXPECT_EQ(g.kind, "side");
  }
}

TEST(Perturb, AimNoiseGrowsWithTheProfilesSigma) {
  std::mt19937_64 rng(7);
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.translation() = Eigen::Vector3d(0.5, 0, 0.8);
  double small = 0, large = 0;
  const ProfileParams expert = profile_params(Profile::kExpert);
  const ProfileParams novice = profile_params(Profile::kNovice);
  for (int i = 0; i < 200; ++i) {
    small += (perturb_grasp(g, expert.aim_sigma_xy, expert.aim_sigma_z, expert.aim_sigma_yaw, rng)
                  .translation() -
              g.translation())
                 .norm();
    large += (perturb_grasp(g, novice.aim_sigma_xy, novice.aim_sigma_z, novice.aim_sigma_yaw, rng)
                  .translation() -
              g.translation())
                 .norm();
  }
  EXPECT_LT(small * 4, large);
  const Eigen::Isometry3d same = perturb_grasp(g, 0, 0, 0, rng);
  EXPECT_TRUE(same.isApprox(g));
}

TEST(Labels, MistakesAtTheConfiguredRate) {
  std::mt19937_64 rng(3);
  int wrong = 0;
  for (int i = 0; i < 2000; ++i) {
    bool mistaken = false;
    const std::string l = choose_label("duck", 0.25, rng, &mistaken);
    EXPECT_FALSE(l.empty());
    EXPECT_LE(l.size(), 64u);
    EXPECT_EQ(mistaken, l != "duck") << l;
    wrong += mistaken;
  }
  EXPECT_NEAR(wrong / 2000.0, 0.25, 0.04);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(choose_label("ball", 0.0, rng), "ball");
  // what a person could not type is cleaned
  EXPECT_EQ(choose_label(std::string("cu\x01p"), 0.0, rng), "cup");
  EXPECT_EQ(choose_label("   ", 0.0, rng), "object");
  EXPECT_EQ(choose_label(std::string(100, 'a'), 0.0, rng).size(), 64u);
}

TEST(Profiles, ParseAndOrder) {
  EXPECT_EQ(*parse_profile("expert"), Profile::kExpert);
  EXPECT_EQ(*parse_profile("novice"), Profile::kNovice);
  Result<Profile> bad = parse_profile("wizard");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "profile");
  const ProfileParams e = profile_params(Profile::kExpert), a = profile_params(Profile::kAverage),
                      n = profile_params(Profile::kNovice);
  EXPECT_LT(e.aim_sigma_xy, a.aim_sigma_xy);
  EXPECT_LT(a.aim_sigma_xy, n.aim_sigma_xy);
  EXPECT_LE(e.label_error_rate, a.label_error_rate);
  EXPECT_LT(a.label_error_rate, n.label_error_rate);
  EXPECT_GT(e.speed, n.speed);
}

TEST(Load, PercentilesAndProcSamples) {
  EXPECT_EQ(percentile({}, 0.5), 0);
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  EXPECT_EQ(percentile(v, 0.5), 50);
  EXPECT_EQ(percentile(v, 0.95), 95);
  EXPECT_EQ(percentile(v, 0.99), 99);
  EXPECT_EQ(percentile(v, 1.0), 100);
  Result<ProcSample> self = sample_process(static_cast<int>(::getpid()));
  ASSERT_TRUE(self.ok()) << self.error().to_string();
  EXPECT_GT(self->rss_mb, 1.0);
  EXPECT_GE(self->cpu_s, 0.0);
  EXPECT_FALSE(sample_process(0).ok());
}

TEST(Load, RejectsOptionsOutsideTheirLimits) {
  LoadOptions o;
  o.endpoint = {"127.0.0.1", 1};
  o.sessions = {0};
  EXPECT_EQ(run_load(o).error().field, "sessions");
  o.sessions = {1};
  o.fps = 31;
  EXPECT_EQ(run_load(o).error().field, "fps");
  o.fps = 30;
  o.seconds = 1;
  EXPECT_EQ(run_load(o).error().field, "seconds");
}

TEST(Bot, WithoutCredentialsOrWithAForeignHostItRefusesToStart) {
  BotOptions o;
  o.endpoint = {"127.0.0.1", 1};
  BotReport r = run_bot(o);
  ASSERT_FALSE(r.status.ok());
  EXPECT_EQ(r.status.error().field, "username");
  o.endpoint = {"10.0.0.1", 80};
  o.link_token = "x";
  r = run_bot(o);
  ASSERT_FALSE(r.status.ok());
  EXPECT_EQ(r.status.error().field, "url");
}

}  // namespace
}  // namespace grasplab::bots
