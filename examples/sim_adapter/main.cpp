// SPDX-License-Identifier: BSD-3-Clause
// The smallest adapter for your own simulator: how its state and commands map onto cmoe's
// adapter contract (sim/adapter.hpp), checked with check_adapter and driven by the locomotion
// task. "YourSim" below stands for your simulator's API; here it is played by the kinematic
// harness behind the conventions simulators commonly use instead of cmoe's: an (x, y, z, w)
// quaternion, world-frame velocities, its own joint order and names. The adapter converts.

#include "cmoe/sim.hpp"

#include <cstdio>
#include <string>
#include <vector>

// ---- stand-in for your simulator -------------------------------------------------------------
class YourSim {
 public:
  // joints in the simulator's order (here: right leg first) and with its own names
  std::vector<std::string> joints() const {
    std::vector<std::string> n;
    for (const char* side : {"R", "L"})
      for (const char* j : {"hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"})
        n.push_back(std::string(side) + "_" + j);
    return n;
  }
  double timestep() const { return h_.physics_dt(); }
  // root pose: position and an (x, y, z, w) quaternion; velocities in the world frame
  void root(double pos[3], double quat_xyzw[4], double lin_world[3], double ang_world[3]) const {
    const cmoe::BasePose p = h_.base_pose();
    const cmoe::BaseTwist t = h_.base_twist();
    const Eigen::Matrix3d R = cmoe::rotation_wxyz(p.quat_wxyz);
    const Eigen::Vector3d lw = R * t.linear, aw = R * t.angular;
    for (int i = 0; i < 3; ++i) {
      pos[i] = p.position(i);
      lin_world[i] = lw(i);
      ang_world[i] = aw(i);
    }
    quat_xyzw[0] = p.quat_wxyz(1);
    quat_xyzw[1] = p.quat_wxyz(2);
    quat_xyzw[2] = p.quat_wxyz(3);
    quat_xyzw[3] = p.quat_wxyz(0);
  }
  // joint state in the simulator's order
  double q(int i) const { return get(&cmoe::KinematicHarness::joint_positions, i); }
  double qd(int i) const { return get(&cmoe::KinematicHarness::joint_velocities, i); }
  double tau(int i) const { return get(&cmoe::KinematicHarness::joint_torques, i); }
  // motor commands in the simulator's order (the G1's LowCmd has the same five fields)
  void motor(int i, double q, double dq, double kp, double kd, double tau) {
    const int k = to_harness(i);
    cmd_.q(k) = q;
    cmd_.qd(k) = dq;
    cmd_.kp(k) = kp;
    cmd_.kd(k) = kd;
    cmd_.tau_ff(k) = tau;
  }
  void push(const double f[3]) { h_.apply_base_force(Eigen::Vector3d(f[0], f[1], f[2])); }
  void step() {
    h_.set_joint_command(cmd_);
    h_.step();
  }
  void reset(double x, double y, double yaw) {
    cmoe::ResetSpec r;
    r.x = x;
    r.y = y;
    r.yaw = yaw;
    h_.reset(r);
  }
  const cmoe::KinematicHarness& world() const { return h_; }  // contacts, feet, terrain

 private:
  static int to_harness(int i) { return i < 6 ? i + 6 : i - 6; }  // R first here, L first there
  double get(void (cmoe::KinematicHarness::*f)(cmoe::VectorRef<double>) const, int i) const {
    cmoe::Vector<double> v(12);
    (h_.*f)(v);
    return v(to_harness(i));
  }
  cmoe::KinematicHarness h_;
  cmoe::JointCommand cmd_ = cmoe::JointCommand::zeros(12);
};

// ---- the adapter: one member per item of the contract ------------------------------------------
class YourSimAdapter {
 public:
  // 1. joint names: the names the robot description uses, in the simulator's order
  std::vector<std::string> joint_names() const {
    std::vector<std::string> out;
    for (const std::string& n : sim_.joints()) out.push_back(std::string(n[0] == 'L' ? "left_" : "right_") + n.substr(2) + "_joint");
    return out;
  }
  double physics_dt() const { return sim_.timestep(); }
  // 2. base pose: (w, x, y, z) quaternion, world position
  cmoe::BasePose base_pose() const {
    double p[3], q[4], l[3], a[3];
    sim_.root(p, q, l, a);
    cmoe::BasePose b;
    b.position = Eigen::Vector3d(p[0], p[1], p[2]);
    b.quat_wxyz = Eigen::Vector4d(q[3], q[0], q[1], q[2]);
    return b;
  }
  // 3. base twist: both velocities in the base frame (rotate the world-frame ones)
  cmoe::BaseTwist base_twist() const {
    double p[3], q[4], l[3], a[3];
    sim_.root(p, q, l, a);
    const Eigen::Matrix3d R = cmoe::rotation_wxyz(Eigen::Vector4d(q[3], q[0], q[1], q[2]));
    cmoe::BaseTwist t;
    t.linear = R.transpose() * Eigen::Vector3d(l[0], l[1], l[2]);
    t.angular = R.transpose() * Eigen::Vector3d(a[0], a[1], a[2]);
    return t;
  }
  cmoe::ImuSample imu() const {
    cmoe::ImuSample s;
    s.quat_wxyz = base_pose().quat_wxyz;
    s.angular_velocity = base_twist().angular;
    return s;
  }
  // 4. joints, the simulator's order (the task maps them by name)
  void joint_positions(cmoe::VectorRef<double> o) const { for (int i = 0; i < 12; ++i) o(i) = sim_.q(i); }
  void joint_velocities(cmoe::VectorRef<double> o) const { for (int i = 0; i < 12; ++i) o(i) = sim_.qd(i); }
  void joint_torques(cmoe::VectorRef<double> o) const { for (int i = 0; i < 12; ++i) o(i) = sim_.tau(i); }
  // 5. feet, contacts and terrain: from your simulator's contact and ray queries
  cmoe::Index n_feet() const { return 2; }
  cmoe::FootContact foot(cmoe::Index i) const { return sim_.world().foot(i); }
  cmoe::Index illegal_contacts() const { return sim_.world().illegal_contacts(); }
  void penalised_contacts(std::vector<double>& f) const { sim_.world().penalised_contacts(f); }
  double terrain_height(double x, double y) const { return sim_.world().terrain_height(x, y); }
  // 6. commands in, step, reset
  void set_joint_command(const cmoe::JointCommand& c) {
    if (c.size() != 12) return;
    for (int i = 0; i < 12; ++i) sim_.motor(i, c.q(i), c.qd(i), c.kp(i), c.kd(i), c.tau_ff(i));
  }
  void apply_base_force(const Eigen::Vector3d& f) {
    const double v[3] = {f.x(), f.y(), f.z()};
    sim_.push(v);
  }
  void step() { sim_.step(); }
  void reset(const cmoe::ResetSpec& r) { sim_.reset(r.x, r.y, r.yaw); }

 private:
  YourSim sim_;
};

static_assert(cmoe::check_simulator_adapter<YourSimAdapter>());

int main() {
  YourSimAdapter adapter;
  const cmoe::RobotDescription robot = cmoe::g1_description();
  // 7. the behaviour checks: frames, names, reset, holding, robustness, determinism
  if (const cmoe::Status s = cmoe::check_adapter(adapter, robot); !s) {
    std::fprintf(stderr, "adapter check failed: %s\n", s.message().c_str());
    return 1;
  }
  std::printf("adapter checks: ok\n");
  // 8. the task on top: observations (527 / 128), rewards, terminations
  cmoe::TaskConfig config;
  cmoe::LocomotionTask<YourSimAdapter> task(config, robot);
  if (const cmoe::Status s = task.bind(adapter); !s) {
    std::fprintf(stderr, "%s\n", s.message().c_str());
    return 1;
  }
  cmoe::Rng rng(1);
  task.reset(adapter, cmoe::EpisodeSpec{}, rng);
  double reward = 0;
  for (int t = 0; t < 50; ++t) reward += task.step(adapter, cmoe::Vector<double>::Zero(12), rng).reward;
  cmoe::Vector<float> obs(task.layout().actor_size);
  task.actor_observation(obs);
  std::printf("50 steps: reward %.4f, observation %ld values, finite %s\n", reward,
              static_cast<long>(obs.size()), obs.allFinite() ? "yes" : "no");
  return obs.allFinite() ? 0 : 1;
}
