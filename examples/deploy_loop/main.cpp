// SPDX-License-Identifier: BSD-3-Clause
// The structure of a robot controller around cmoe::PolicyController, with the kinematic
// harness as the robot:
//
//   PD thread, 500 Hz      takes the newest policy command (wait-free), checks its age (the
//                          watchdog: no fresh command within `watchdog` -> a damping command),
//                          sends it to the motors (here: the harness, stepped 2 ms), publishes
//                          the low-level state (wait-free)
//   policy thread, 50 Hz   takes the newest state, builds the height grid (here: sampled from
//                          the terrain at the robot's pose; on a robot, the mapping stack's grid
//                          with its own time stamp), runs PolicyController::step, publishes
//                          the command
//
// Both threads keep timing statistics (period jitter and the time their work takes) in
// preallocated arrays and print p50 / p99 / max at the end.
//
//   deploy_loop [--model POLICY_FILE] [--seconds S] [--terrain flat|slope|stairs_up|...]
//               [--speed V] [--inject-nan-at S]
//
// Without a model it runs a network whose experts output zero (the robot holds its default
// pose), so that the loop itself can be watched.

#include "cmoe/deploy.hpp"
#include "cmoe/io/deploy_formats.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/terrain/elevation_map.hpp"
#include "cmoe/terrain/generators.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kJoints = 12, kHeights = 77;

// what the motors report (a Unitree LowState: imu_state, motor_state[i].q / dq)
struct StateMsg {
  double time = 0;
  std::array<double, 3> gyro{};
  std::array<double, 4> quat{{1, 0, 0, 0}};
  std::array<double, kJoints> q{}, qd{};
  std::array<double, 3> position{};  // odometry, for the height grid's pose
  std::uint64_t tick = 0;
};
// what the policy asks of the motors (a Unitree LowCmd: motor_cmd[i].q / dq / kp / kd / tau)
struct CommandMsg {
  double time = 0;
  std::array<double, kJoints> q{}, kp{}, kd{};
  int mode = 0;  // cmoe::ControllerMode
  std::uint64_t tick = 0;
};

// durations of one loop, preallocated
struct Timing {
  std::vector<double> jitter_us, work_us;
  explicit Timing(std::size_t n) {
    jitter_us.reserve(n);
    work_us.reserve(n);
  }
  static void percentiles(std::vector<double> v, double& p50, double& p99, double& mx) {
    if (v.empty()) {
      p50 = p99 = mx = 0;
      return;
    }
    std::sort(v.begin(), v.end());
    auto at = [&v](double q) { return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))]; };
    p50 = at(0.5);
    p99 = at(0.99);
    mx = v.back();
  }
  void print(const char* name, double period_us) const {
    double j50, j99, jmax, w50, w99, wmax;
    percentiles(jitter_us, j50, j99, jmax);
    percentiles(work_us, w50, w99, wmax);
    std::printf("%-8s %7zu ticks of %5.0f us | jitter p50 %6.1f p99 %7.1f max %7.1f us | work p50 %6.1f p99 %7.1f max %7.1f us\n", name,
                work_us.size(), period_us, j50, j99, jmax, w50, w99, wmax);
  }
};

std::shared_ptr<const cmoe::ActorCritic<float>> zero_output_network() {
  cmoe::Rng rng(1);
  cmoe::ActorCritic<float> m = cmoe::make_actor_critic<float>(cmoe::official_config(), rng);
  for (auto& e : m.actors.experts) {
    e.layers.back().W.setZero();
    e.layers.back().b.setZero();
  }
  return std::make_shared<const cmoe::ActorCritic<float>>(std::move(m));
}

bool parse_terrain(const std::string& s, cmoe::TerrainType& out) {
  for (int i = 0; i <= static_cast<int>(cmoe::TerrainType::Mix2); ++i)
    if (s == cmoe::to_string(static_cast<cmoe::TerrainType>(i))) {
      out = static_cast<cmoe::TerrainType>(i);
      return true;
    }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  std::string model_path;
  double seconds = 10, speed = 0.5, inject_at = -1;
  cmoe::TerrainType terrain = cmoe::TerrainType::Flat;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--model" && i + 1 < argc) model_path = argv[++i];
    else if (a == "--seconds" && i + 1 < argc) seconds = std::atof(argv[++i]);
    else if (a == "--speed" && i + 1 < argc) speed = std::atof(argv[++i]);
    else if (a == "--inject-nan-at" && i + 1 < argc) inject_at = std::atof(argv[++i]);
    else if (a == "--terrain" && i + 1 < argc && parse_terrain(argv[i + 1], terrain)) ++i;
    else {
      std::fprintf(stderr, "usage: deploy_loop [--model POLICY_FILE] [--seconds S] [--terrain NAME] [--speed V] [--inject-nan-at S]\n");
      return 2;
    }
  }
  if (!(seconds > 0 && seconds < 3600)) return 2;

  // the policy and its controller (all allocation here, before the loops start)
  cmoe::PolicySpec spec = cmoe::paper_policy_spec();
  std::shared_ptr<const cmoe::ActorCritic<float>> network;
  if (!model_path.empty()) {
    auto p = cmoe::io::load_policy(model_path);  // the test vector is checked here
    if (!p) {
      std::fprintf(stderr, "%s\n", p.error().message().c_str());
      return 1;
    }
    spec = p.value().spec;
    network = std::make_shared<const cmoe::ActorCritic<float>>(std::move(p).value().network);
  } else {
    network = zero_output_network();
  }
  cmoe::HarnessConfig hc;
  hc.physics_dt = 0.002;  // the motors' 500 Hz
  cmoe::KinematicHarness robot(hc);
  cmoe::ControllerConfig cc;
  cc.robot_joint_names = robot.joint_names();  // the "motor order", matched by name
  auto made = cmoe::make_controller(spec, network, cc);
  if (!made) {
    std::fprintf(stderr, "%s\n", made.error().message().c_str());
    return 1;
  }
  cmoe::PolicyController controller = std::move(made).value();
  cmoe::Rng trng(3);
  auto field = std::make_shared<const cmoe::Heightfield>(cmoe::make_runway(terrain, 0.3, trng).field);
  if (!robot.set_terrain(field).ok()) return 1;
  cmoe::ResetSpec rs;
  rs.x = 1.0;
  rs.y = 1.5;
  robot.reset(rs);

  cmoe::LatestValue<StateMsg> states;
  cmoe::LatestValue<CommandMsg> commands;
  std::atomic<bool> stop{false};
  const double pd_dt = 0.002, policy_dt = spec.policy_dt(), watchdog = 5 * policy_dt;
  const std::size_t pd_ticks = static_cast<std::size_t>(seconds / pd_dt) + 8, policy_ticks = static_cast<std::size_t>(seconds / policy_dt) + 8;
  Timing pd_timing(pd_ticks), policy_timing(policy_ticks);
  std::uint64_t watchdog_trips = 0;
  std::array<std::uint64_t, 3> modes{};
  const Clock::time_point t0 = Clock::now();
  auto since = [t0](Clock::time_point t) { return std::chrono::duration<double>(t - t0).count(); };

  // the PD / command thread: the robot's side
  std::thread pd([&] {
    CommandMsg cmd;
    bool have = false;
    cmoe::JointCommand jc = cmoe::JointCommand::zeros(kJoints);
    Eigen::Matrix<double, kJoints, 1> q, qd;
    Clock::time_point next = t0;
    for (std::uint64_t tick = 0; !stop.load(std::memory_order_relaxed); ++tick) {
      std::this_thread::sleep_until(next);
      const Clock::time_point start = Clock::now();
      pd_timing.jitter_us.push_back(std::chrono::duration<double, std::micro>(start - next).count());
      const double now = since(start);
      if (commands.take(cmd)) have = true;
      robot.joint_positions(q);
      const bool fresh = have && now - cmd.time <= watchdog;
      for (int i = 0; i < kJoints; ++i) {
        jc.q(i) = fresh ? cmd.q[static_cast<std::size_t>(i)] : q(i);  // stale: damp where the joints are
        jc.qd(i) = 0;
        jc.kp(i) = fresh ? cmd.kp[static_cast<std::size_t>(i)] : 0.0;
        jc.kd(i) = fresh ? cmd.kd[static_cast<std::size_t>(i)] : 5.0;
        jc.tau_ff(i) = 0;
      }
      if (!fresh && have) ++watchdog_trips;
      robot.set_joint_command(jc);
      robot.step();
      StateMsg s;
      s.time = now;
      s.tick = tick;
      const cmoe::ImuSample imu = robot.imu();
      const cmoe::BasePose pose = robot.base_pose();
      robot.joint_positions(q);
      robot.joint_velocities(qd);
      for (int k = 0; k < 3; ++k) s.gyro[static_cast<std::size_t>(k)] = imu.angular_velocity(k);
      for (int k = 0; k < 4; ++k) s.quat[static_cast<std::size_t>(k)] = imu.quat_wxyz(k);
      for (int k = 0; k < 3; ++k) s.position[static_cast<std::size_t>(k)] = pose.position(k);
      for (int i = 0; i < kJoints; ++i) {
        s.q[static_cast<std::size_t>(i)] = q(i);
        s.qd[static_cast<std::size_t>(i)] = qd(i);
      }
      states.publish(s);
      pd_timing.work_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - start).count());
      next += std::chrono::microseconds(2000);
      if (pd_timing.work_us.size() + 1 >= pd_ticks) break;
    }
  });

  // the policy thread
  std::thread policy([&] {
    StateMsg s;
    bool have = false, injected = false;
    std::array<float, kHeights> heights{};
    cmoe::Measurement m;
    Clock::time_point next = t0;
    const auto period = std::chrono::microseconds(static_cast<long>(std::lround(policy_dt * 1e6)));
    while (!stop.load(std::memory_order_relaxed)) {
      std::this_thread::sleep_until(next);
      const Clock::time_point start = Clock::now();
      policy_timing.jitter_us.push_back(std::chrono::duration<double, std::micro>(start - next).count());
      if (states.take(s)) have = true;
      if (have) {
        // the height grid at the robot's pose (the mapping stack's job on a robot)
        cmoe::MapPose mp;
        mp.x = s.position[0];
        mp.y = s.position[1];
        mp.z = s.position[2];
        mp.yaw = cmoe::yaw_wxyz(Eigen::Vector4d(s.quat[0], s.quat[1], s.quat[2], s.quat[3]));
        Eigen::Map<cmoe::Vector<float>> hv(heights.data(), kHeights);
        cmoe::sample_elevation_map(*field, spec.map, mp, hv);
        m.angular_velocity = Eigen::Vector3d(s.gyro[0], s.gyro[1], s.gyro[2]);
        m.quat_wxyz = Eigen::Vector4d(s.quat[0], s.quat[1], s.quat[2], s.quat[3]);
        if (inject_at >= 0 && !injected && s.time >= inject_at) {  // a bad encoder reading, once
          s.q[2] = std::nan("");
          injected = true;
        }
        m.joint_positions = s.q.data();
        m.joint_velocities = s.qd.data();
        m.command = Eigen::Vector3d(speed, 0, 0);
        m.heights = heights.data();
        m.heights_time = s.time;
        m.time = since(Clock::now());
        const cmoe::ControllerOutput& out = controller.step(m);
        CommandMsg c;
        c.time = since(Clock::now());
        c.mode = static_cast<int>(out.mode);
        for (int i = 0; i < kJoints; ++i) {
          c.q[static_cast<std::size_t>(i)] = out.q(i);
          c.kp[static_cast<std::size_t>(i)] = out.kp(i);
          c.kd[static_cast<std::size_t>(i)] = out.kd(i);
        }
        commands.publish(c);
        ++modes[static_cast<std::size_t>(c.mode)];
      }
      policy_timing.work_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - start).count());
      next += period;
      if (policy_timing.work_us.size() + 1 >= policy_ticks) break;
    }
  });

  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop.store(true);
  pd.join();
  policy.join();

  const cmoe::BasePose end = robot.base_pose();
  const cmoe::ControllerStats& st = controller.stats();
  std::printf("deploy loop: %.1f s on %s, %s\n", seconds, cmoe::to_string(terrain), model_path.empty() ? "a zero-output network" : model_path.c_str());
  pd_timing.print("pd", pd_dt * 1e6);
  policy_timing.print("policy", policy_dt * 1e6);
  std::printf("controller: %llu ticks, %llu good, %llu faulted; modes running %llu, holding %llu, damping %llu; watchdog trips %llu\n",
              static_cast<unsigned long long>(st.ticks), static_cast<unsigned long long>(st.good_ticks),
              static_cast<unsigned long long>(st.faulted_ticks), static_cast<unsigned long long>(modes[0]),
              static_cast<unsigned long long>(modes[1]), static_cast<unsigned long long>(modes[2]),
              static_cast<unsigned long long>(watchdog_trips));
  std::printf("robot: pelvis at x %.2f m, %.2f m above the ground, %s\n", end.position.x(),
              end.position.z() - robot.terrain_height(end.position.x(), end.position.y()), robot.illegal_contacts() ? "fallen" : "up");
  // success: the loop ran, the policy ran, and a fault (if injected) was answered
  const bool ran = st.good_ticks > 0 && pd_timing.work_us.size() > 10;
  const bool fault_handled = inject_at < 0 || (st.faulted_ticks > 0 && modes[1] + modes[2] > 0);
  return ran && fault_handled ? 0 : 1;
}
