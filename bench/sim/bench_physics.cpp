// Physics real-time factor: simulated seconds per wall second for the lab
// scene (PR2 grippers + the ten default objects) at 240 Hz, idle and while
// an arm sweeps the table, plus the time of one grasp trial.
//   bench_physics [seconds-per-run]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/environment.hpp"
#include "grasplab/sim/grasp_executor.hpp"

using namespace grasplab;
using namespace grasplab::sim;
using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::unique_ptr<Environment> make(std::uint64_t seed, int quiet_iterations = -1) {
  EnvironmentConfig c;
  c.seed = seed;
  if (quiet_iterations > 0) c.quiet_solver_iterations = quiet_iterations;
  Result<std::unique_ptr<Environment>> env = Environment::create(c);
  if (!env) {
    std::fprintf(stderr, "%s\n", env.error().to_string().c_str());
    std::exit(1);
  }
  return std::move(env.value());
}

}  // namespace

int main(int argc, char** argv) {
  const double run = argc > 1 ? std::atof(argv[1]) : 10.0;
  std::printf("physics: 10 objects, 2 grippers, 240 Hz, %.0f simulated s per run\n\n", run);
  std::printf("%-34s %12s %12s\n", "scenario", "wall s", "x real time");

  auto env = make(7);
  auto t0 = Clock::now();
  env->step(run);
  double wall = seconds_since(t0);
  std::printf("%-34s %12.3f %12.1f\n", "objects at rest (sleeping)", wall, run / wall);

  // what a participant does most of the time: the gripper moves in free air
  // 30 cm above the table (a circle of 8 cm radius every 2 s, commanded at
  // 30 Hz), the objects asleep; with the quiet-step solver and, for
  // comparison, with every step at the full iteration count
  for (int quiet : {-1, EnvironmentConfig{}.solver_iterations}) {
    env = make(7, quiet);
    env->step(2.0);  // let everything fall asleep
    t0 = Clock::now();
    for (int i = 0; i < static_cast<int>(run * 30); ++i) {
      const double phase = 2 * M_PI * i / 60.0;
      Pose p;
      p.position = {0.55 + 0.08 * std::cos(phase), -0.25 + 0.08 * std::sin(phase), 1.02};
      (void)env->set_gripper_target(Arm::kRight, p);
      env->step(1.0 / 30);
    }
    wall = seconds_since(t0);
    std::printf("%-34s %12.3f %12.1f\n",
                quiet < 0 ? "gripper in free air" : "... every step at full iterations", wall,
                run / wall);
  }

  // keep every body awake: sweep the right gripper to and fro over the table
  env = make(7);
  env->set_gripper_closed(Arm::kRight, true);
  t0 = Clock::now();
  double simulated = 0;
  for (int i = 0; simulated < run; ++i) {
    Pose p;
    p.position = {0.45 + 0.05 * (i % 4), i % 2 ? -0.45 : 0.05, 0.72};
    (void)env->set_gripper_target(Arm::kRight, p);
    env->step(1.0);
    simulated += 1.0;
  }
  wall = seconds_since(t0);
  std::printf("%-34s %12.3f %12.1f\n", "gripper sweeping through objects", wall, simulated / wall);

  // a whole scripted grasp trial (what one epsilon-greedy trial costs)
  const char* objects[] = {"ball", "cup", "bowl", "duck", "phone"};
  t0 = Clock::now();
  double trial_sim = 0;
  int ok = 0;
  for (const char* name : objects) {
    auto e = make(11);
    const double start = e->sim_time();
    Result<GraspPlan> plan = top_down_grasp_for(*e, name);
    if (plan) ok += execute_grasp(*e, *plan).succeeded;
    trial_sim += e->sim_time() - start;
  }
  wall = seconds_since(t0);
  std::printf("%-34s %12.3f %12.1f\n", "5 grasp trials (incl. scene setup)", wall,
              trial_sim / wall);
  std::printf("\n%d of 5 scripted grasps succeeded; %.2f wall s per trial\n", ok, wall / 5);
  std::printf("resets (blow-ups) seen: %d\n", env->reset_count());
  return 0;
}
