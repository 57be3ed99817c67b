// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The contract a simulator implements to run CMoE tasks: state out, joint commands in, step and
/// reset. Nothing about observations, rewards or noise lives here; that is the task layer's
/// (sim/locomotion_task.hpp).
///
/// Frames and units, fixed by the types below:
///   world frame   z up, metres; the terrain height is a world z
///   base frame    the pelvis; BaseTwist holds both velocities in it
///   quaternion    (w, x, y, z), rotating base-frame vectors into the world (Isaac Gym's root
///                 state is (x, y, z, w): convert before filling BasePose)
///   joints        the adapter's own order, named by `joint_names()`; the task maps them to the
///                 policy's order by name
///
/// An adapter `A` provides (const unless marked):
///
///   std::vector<std::string> joint_names()      joint order of every joint vector below
///   double physics_dt()                          seconds per `step()`
///   BasePose base_pose()                         world position, (w, x, y, z) orientation
///   BaseTwist base_twist()                       linear and angular velocity, base frame
///   ImuSample imu()                              what the pelvis IMU reads
///   void joint_positions(VectorRef<double>)      rad
///   void joint_velocities(VectorRef<double>)     rad/s
///   void joint_torques(VectorRef<double>)        the torque applied in the last step (N m)
///   Index n_feet()                               2 for the G1
///   FootContact foot(Index i)                    pose, velocity, contact force, sole points
///   Index illegal_contacts()                     bodies touching the world that end an episode
///   void penalised_contacts(std::vector<double>&)  |F| of bodies whose contact is penalised
///   double terrain_height(double x, double y)    ground truth under a world point
///   void set_joint_command(const JointCommand&)  (mutable) held until the next call
///   void apply_base_force(const Eigen::Vector3d&)  (mutable) world force on the base for the
///                                                next step (pushes, disturbances)
///   void step()                                  (mutable) one physics step
///   void reset(const ResetSpec&)                 (mutable) a new episode
///
/// Optional, detected by `has_heightfield_terrain_v<A>`:
///
///   const Heightfield* terrain()                 the heightfield terrain_height reads
///                                                bilinearly (height_bilinear), or null; the task
///                                                then samples its height maps from it directly
///                                                (check_adapter verifies the two agree)
///
/// `is_simulator_adapter_v<A>` tells whether `A` has all of these with the right types;
/// `check_simulator_adapter<A>()` static-asserts each one with a message naming it. With C++20
/// the same is the concept `cmoe::SimulatorAdapter`.

#include "cmoe/core/types.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Geometry>
CMOE_EIGEN_INCLUDE_END

#include <array>        // array
#include <string>       // string
#include <type_traits>  // void_t, is_same
#include <utility>      // declval
#include <vector>       // vector

namespace cmoe {

struct Heightfield;  // terrain/heightfield.hpp

/// Base pose in the world.
struct BasePose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector4d quat_wxyz = Eigen::Vector4d(1, 0, 0, 0);
};

/// Base velocities, both in the base frame.
struct BaseTwist {
  Eigen::Vector3d linear = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular = Eigen::Vector3d::Zero();
};

/// The pelvis IMU.
struct ImuSample {
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();     ///< base frame (rad/s)
  Eigen::Vector3d linear_acceleration = Eigen::Vector3d::Zero();  ///< specific force, base frame
  Eigen::Vector4d quat_wxyz = Eigen::Vector4d(1, 0, 0, 0);
};

/// One foot, in the world.
struct FootContact {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< foot (ankle roll) frame origin
  Eigen::Vector4d quat_wxyz = Eigen::Vector4d(1, 0, 0, 0);
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d contact_force = Eigen::Vector3d::Zero();  ///< the ground's force on the foot (N)
  std::array<Eigen::Vector3d, 4> sole_points{};             ///< the sole's sample points
  bool contact = false;
};

/// Joint-space command per joint, the adapter's order (as a Unitree LowCmd): the adapter applies
/// tau = kp (q - q_meas) + kd (qd - qd_meas) + tau_ff at its physics rate, clipped to its limits.
struct JointCommand {
  Vector<double> q, qd, kp, kd, tau_ff;

  static JointCommand zeros(Index n) {
    JointCommand c;
    for (Vector<double>* v : {&c.q, &c.qd, &c.kp, &c.kd, &c.tau_ff}) *v = Vector<double>::Zero(n);
    return c;
  }
  Index size() const noexcept { return q.size(); }
};

/// What a new episode starts from. The terrain is the adapter's own business (each adapter has
/// its way to load one); this is what every adapter can place.
struct ResetSpec {
  double x = 0, y = 0;  ///< world xy of the base; z is set so the feet stand on the terrain
  double yaw = 0;
  Vector<double> q;   ///< joint positions (adapter order); empty: the adapter's default pose
  Vector<double> qd;  ///< empty: zero
  Eigen::Vector3d base_linear_velocity = Eigen::Vector3d::Zero();  ///< world
};

namespace detail {
template <class A, class = void>
struct has_joint_names : std::false_type {};
template <class A>
struct has_joint_names<A, std::void_t<decltype(std::vector<std::string>(std::declval<const A&>().joint_names()))>>
    : std::true_type {};

template <class A, class = void>
struct has_physics_dt : std::false_type {};
template <class A>
struct has_physics_dt<A, std::void_t<decltype(static_cast<double>(std::declval<const A&>().physics_dt()))>>
    : std::true_type {};

template <class A, class T, class = void>
struct returns_base_pose : std::false_type {};
template <class A, class T>
struct returns_base_pose<A, T, std::void_t<decltype(std::declval<const A&>().base_pose())>>
    : std::is_same<decltype(std::declval<const A&>().base_pose()), T> {};

template <class A, class = void>
struct has_base_twist : std::false_type {};
template <class A>
struct has_base_twist<A, std::void_t<decltype(std::declval<const A&>().base_twist())>>
    : std::is_same<decltype(std::declval<const A&>().base_twist()), BaseTwist> {};

template <class A, class = void>
struct has_imu : std::false_type {};
template <class A>
struct has_imu<A, std::void_t<decltype(std::declval<const A&>().imu())>>
    : std::is_same<decltype(std::declval<const A&>().imu()), ImuSample> {};

template <class A, class = void>
struct has_joint_state : std::false_type {};
template <class A>
struct has_joint_state<A, std::void_t<decltype(std::declval<const A&>().joint_positions(std::declval<VectorRef<double>>())),
                                      decltype(std::declval<const A&>().joint_velocities(std::declval<VectorRef<double>>())),
                                      decltype(std::declval<const A&>().joint_torques(std::declval<VectorRef<double>>()))>>
    : std::true_type {};

template <class A, class = void>
struct has_feet : std::false_type {};
template <class A>
struct has_feet<A, std::void_t<decltype(static_cast<Index>(std::declval<const A&>().n_feet())),
                               decltype(std::declval<const A&>().foot(Index(0)))>>
    : std::is_same<decltype(std::declval<const A&>().foot(Index(0))), FootContact> {};

template <class A, class = void>
struct has_contacts : std::false_type {};
template <class A>
struct has_contacts<A, std::void_t<decltype(static_cast<Index>(std::declval<const A&>().illegal_contacts())),
                                   decltype(std::declval<const A&>().penalised_contacts(std::declval<std::vector<double>&>()))>>
    : std::true_type {};

template <class A, class = void>
struct has_terrain_height : std::false_type {};
template <class A>
struct has_terrain_height<A, std::void_t<decltype(static_cast<double>(std::declval<const A&>().terrain_height(0.0, 0.0)))>>
    : std::true_type {};

template <class A, class = void>
struct has_actuation : std::false_type {};
template <class A>
struct has_actuation<A, std::void_t<decltype(std::declval<A&>().set_joint_command(std::declval<const JointCommand&>())),
                                    decltype(std::declval<A&>().apply_base_force(std::declval<const Eigen::Vector3d&>())),
                                    decltype(std::declval<A&>().step()),
                                    decltype(std::declval<A&>().reset(std::declval<const ResetSpec&>()))>>
    : std::true_type {};

template <class A, class = void>
struct has_heightfield_terrain : std::false_type {};
template <class A>
struct has_heightfield_terrain<A, std::void_t<decltype(std::declval<const A&>().terrain())>>
    : std::is_same<decltype(std::declval<const A&>().terrain()), const Heightfield*> {};
}  // namespace detail

/// Whether `A` exposes the heightfield its terrain_height reads (optional; see the file comment).
template <class A>
inline constexpr bool has_heightfield_terrain_v = detail::has_heightfield_terrain<A>::value;

/// Whether `A` implements the whole adapter contract (see the file comment).
template <class A>
inline constexpr bool is_simulator_adapter_v =
    detail::has_joint_names<A>::value && detail::has_physics_dt<A>::value &&
    detail::returns_base_pose<A, BasePose>::value && detail::has_base_twist<A>::value &&
    detail::has_imu<A>::value && detail::has_joint_state<A>::value && detail::has_feet<A>::value &&
    detail::has_contacts<A>::value && detail::has_terrain_height<A>::value &&
    detail::has_actuation<A>::value;

/// Static-asserts every part of the contract, each with its own message; returns true.
template <class A>
constexpr bool check_simulator_adapter() {
  static_assert(detail::has_joint_names<A>::value, "adapter: needs joint_names() const -> std::vector<std::string>");
  static_assert(detail::has_physics_dt<A>::value, "adapter: needs physics_dt() const -> double");
  static_assert(detail::returns_base_pose<A, BasePose>::value, "adapter: needs base_pose() const -> BasePose");
  static_assert(detail::has_base_twist<A>::value, "adapter: needs base_twist() const -> BaseTwist (base frame)");
  static_assert(detail::has_imu<A>::value, "adapter: needs imu() const -> ImuSample");
  static_assert(detail::has_joint_state<A>::value,
                "adapter: needs joint_positions/joint_velocities/joint_torques(VectorRef<double>) const");
  static_assert(detail::has_feet<A>::value, "adapter: needs n_feet() const and foot(Index) const -> FootContact");
  static_assert(detail::has_contacts<A>::value,
                "adapter: needs illegal_contacts() const -> Index and penalised_contacts(std::vector<double>&) const");
  static_assert(detail::has_terrain_height<A>::value, "adapter: needs terrain_height(double, double) const -> double");
  static_assert(detail::has_actuation<A>::value,
                "adapter: needs set_joint_command(const JointCommand&), apply_base_force(const Eigen::Vector3d&), "
                "step() and reset(const ResetSpec&)");
  return true;
}

#if defined(__cpp_concepts) && __cpp_concepts >= 201907L
/// C++20: the contract as a concept.
template <class A>
concept SimulatorAdapter = is_simulator_adapter_v<A>;
#endif

}  // namespace cmoe
