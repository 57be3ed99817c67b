// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The kinematic harness: a physics-free, deterministic G1 leg model on a heightfield that
/// implements the adapter contract (sim/adapter.hpp), fast enough to train on a laptop core.
///
/// The model, per physics step (0.005 s by default):
///   1. Joints. Each joint follows I q'' = tau - tau_load with tau = kp (q* - q) + kd (qd* - qd)
///      + tau_ff clipped to the effort limit, q' clipped to the velocity limit and q to the
///      position limits (semi-implicit Euler). On a supporting leg, tau_load is gravity's pull
///      on the body through that joint (the derivative of M g z_CoM with the foot held), and the
///      body's mass about the joint's axis adds to its inertia, so a supporting leg sags under
///      load and moves the body slowly, a swinging leg quickly.
///   2. Pinned feet. A foot on the ground is pinned: it does not move. The pelvis pose is the
///      pinned foot's pose composed with the inverse of its leg's forward kinematics; in double
///      support, the two feet's answers blended by their load shares (the lever rule). The
///      closed chain is then resolved in the joints (`joint_compliance`): each pinned leg's
///      joints move so that its foot stays on its pin sideways and in orientation (heights stay
///      the blend's: the pelvis rests on the higher leg and the other foot rises). So the
///      pelvis moves by the load-weighted compromise of the two legs, and feet on the ground
///      do not slide; the joints move within their position and velocity limits, a joint at a
///      limit held while the others take up the rest, and the move leaves the joint rates as
///      the joints' dynamics made them (`compliance_rates`). (With `joint_compliance` 0, the
///      model before it, the feet take the disagreement: the pins follow them sideways,
///      reported as slip; `slip_tolerance` then bounds that.) The blend's weight moves from
///      one leg to the other over at least `shift_time`, and a foot lifts off only once the
///      weight has left its leg, so the pelvis does not jump between legs that disagree. A
///      free foot follows from its leg's kinematics. Base velocities are finite differences
///      of the pelvis pose.
///   3. Support switch. A swinging foot touches down when its sole reaches the terrain moving
///      down (within `contact_epsilon`): it is pinned where it landed and becomes the stance
///      foot; it turns flat onto the surface (or the plane of a slope) within `settle_time`.
///      Its sole points within `support_epsilon` of the surface are its support. A foot in
///      double support lifts off when its leg puts it `lift_height` above its pin (once it has taken its load); the
///      stance passes to the other foot when that one carries most of the load.
///   4. Faces. Each step the swinging sole is swept against the terrain: sinking up to
///      `climb_tolerance` into a surface is a landing, deeper means it hit a face: a stumble
///      (a horizontal contact force), and beyond `trip_depth` a trip, counted as an illegal
///      contact (a body part other than the sole struck the world).
///   5. Tipping. The zero-moment point p = c - (z_c / g) c'' (c'' from the stance leg's joint
///      rates and the stance foot's turn while it settles; quasi-static, c'' = 0, in double
///      support) is checked against the support polygon
///      (the supporting sole points of the feet in contact, widened by the support margins). Outside it, the robot tips
///      about the support like an inverted pendulum (displacement d'' = g / z_c e + F_ext / M,
///      e the ZMP's distance outside); the tilt |d| / z_c about z x d composes into the base
///      orientation, so roll, pitch and projected gravity see a real fall. When the capture
///      point is inside the support the ankle strategy pulls the tilt back within
///      `recover_time`, as long as the tilt is below `recover_limit`. External forces (pushes) act on the tipping displacement.
///   6. Contacts. Thigh and shank sample spheres below the terrain are illegal contacts; knees
///      and hips close to it are penalised contacts. The foot forces are M (g + c'') shared by
///      the lever rule in double support.
///
/// Stated limits: no friction or slip on a full foothold, no impacts, no flight phase (one foot
/// is always pinned), inertia only on the diagonal, forces synthetic. Absolute success rates are
/// not comparable with a physics engine's; the harness is for the protocol, for ranking
/// controllers, and for fast training.

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/robot/robot_state.hpp"
#include "cmoe/sim/adapter.hpp"
#include "cmoe/sim/leg_kinematics.hpp"
#include "cmoe/terrain/heightfield.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // clamp, min, max
#include <array>      // array
#include <cmath>      // sqrt, isfinite
#include <memory>     // shared_ptr
#include <string>     // string
#include <utility>    // pair
#include <vector>     // vector

namespace cmoe {

/// The harness's parameters (see the file comment for what each does).
struct HarnessConfig {
  RobotDescription robot = g1_description();
  LegGeometry leg = LegGeometry::from(g1_description());
  double physics_dt = 0.005;
  /// Rotor and link inertia of each leg joint (hip pitch, roll, yaw, knee, ankle pitch, roll).
  std::array<double, 6> joint_inertia{{0.10, 0.10, 0.06, 0.10, 0.03, 0.03}};
  /// A supporting joint's inertia is the joint's times this (it carries the body).
  double stance_inertia_scale = 3.0;
  /// Adds the body's inertia through each supporting joint (the 6 x 6 joint-space inertia of
  /// the body on the pinned foot, scaled by this). 0 keeps the joints independent. With it the
  /// ankles hold a 32 kg inverted pendulum with kp = 40, which a policy must balance actively.
  double body_inertia_coupling = 0.0;
  Eigen::Vector3d body_inertia = Eigen::Vector3d(1.2, 1.0, 0.4);  ///< about the CoM (kg m^2)
  double load_scale = 1.0;    ///< scales gravity's load on supporting joints
  /// Gravity loads the ankles too. Off by default: with independent joints the ankle's share of
  /// the body's weight is the tipping model's (the ZMP leaving the foot), not a joint load.
  bool ankle_load = false;
  double payload = 0.0;                ///< added to the robot's mass (kg)
  double com_height = 0.0;             ///< CoM above the pelvis origin, base frame (m)
  double gravity = 9.81;
  double contact_epsilon = 0.01;  ///< a sole point this close counts as touching (m)
  /// A pinned foot in double support lifts off when its leg puts it this far above its pin,
  /// once it has taken its load (`blend_time`): below it, the legs' disagreement in the closed
  /// chain is absorbed, as compliance and the other leg's tracking error would be (m).
  double lift_height = 0.02;
  double support_epsilon = 0.03;  ///< sole points this close to the surface support (m)
  double climb_tolerance = 0.02;  ///< sinking this far is a landing, more is a face (m)
  double trip_depth = 0.05;       ///< hitting a face deeper than this is a trip (m)
  double recover_time = 0.15;     ///< time constant of the ankle strategy (s)
  /// The ankle strategy recovers tilts below this (rad); a body tilted further falls on.
  double recover_limit = 0.5;
  /// The support polygon reaches this far beyond the supporting sole points, ahead/behind and
  /// sideways (m): what the hip strategy and the unmodelled upper body add to the sole. The
  /// lateral default keeps single support on one foot stable without a sideways sway; 0 and 0
  /// is the bare sole.
  double support_margin_x = 0.02, support_margin_y = 0.08;
  double settle_time = 0.05;      ///< a landed foot turns flat onto the surface in about this (s)
  double blend_time = 0.05;       ///< a landed foot takes its load share over this (s)
  /// In double support the pelvis pose is the two legs' answers blended; the blend's weight
  /// moves by at most physics_dt / shift_time per step, and a foot lifts off only once the
  /// weight has left its leg, so the pelvis never jumps between legs that disagree (0: the
  /// weight follows the load shares at once).
  double shift_time = 0.05;
  /// The share of the two legs' disagreement in double support that their joints absorb, in
  /// [0, 1]. After the blend places the pelvis, each pinned leg's joints move (a damped
  /// inverse-kinematics step) this share of the way towards putting its foot on its pin,
  /// sideways and in orientation (the height stays the blend's), and the joint rates take up
  /// the move, within the velocity limits, as a constraint would make them. 1 (the
  /// default): the feet stay on their pins and the pelvis moves by the load-weighted
  /// compromise of the legs. What is left over slides the feet (below). 0: the model before
  /// it, in which the feet take all of it, so that legs that disagree in a steady pattern move
  /// both feet forward without a step (the policies trained on it did; docs/results.md).
  double joint_compliance = 1.0;
  /// The share of that move the joint rates take up, in [0, 1]. 0 (the default): the move
  /// closes the chain in the joint positions, and the rates stay what the joints' dynamics
  /// made them (a position projection, as constraint solvers stabilise a closed chain). 1: the
  /// model before it, in which the rates took up the whole move, divided by the step, so a
  /// correction of a few centimetres became a rate that the next step carried on; in double
  /// support a leg driven against the chain then pitched the pelvis by tens of rad/s
  /// (docs/results.md).
  double compliance_rates = 0.0;
  /// What the joints leave over moves a pinned foot off its pin; the pin follows it sideways
  /// only by what exceeds this (m). 0 (the default): it follows at once (the slide that
  /// `HarnessEvents` reports as slip). Matters only with `joint_compliance` below 1.
  double slip_tolerance = 0.0;
  double acceleration_filter = 0.2;  ///< low-pass weight per step of the CoM acceleration
  double max_acceleration = 6.0;     ///< the CoM acceleration the ZMP reads is capped at this (m/s^2)
  double thigh_radius = 0.05, shank_radius = 0.035, pelvis_radius = 0.08;
  double penalised_clearance = 0.02;  ///< knees and hips closer than this touch (m)
};

inline Status validate(const HarnessConfig& c) {
  if (Status s = validate(c.robot); !s) return s;
  if (c.robot.n_joints() != 12)
    return make_error(ErrorCode::InvalidArgument, "robot/joints", "12 leg joints (left 6, right 6)",
                      std::to_string(c.robot.n_joints()));
  auto pos = [](const char* n, double v) -> Status {
    if (!(v > 0 && std::isfinite(v))) return make_error(ErrorCode::OutOfRange, n, "> 0 and finite", std::to_string(v));
    return {};
  };
  for (const auto& [n, v] : {std::pair<const char*, double>{"physics_dt", c.physics_dt},
                             {"gravity", c.gravity},
                             {"contact_epsilon", c.contact_epsilon},
                             {"lift_height", c.lift_height},
                             {"support_epsilon", c.support_epsilon},
                             {"climb_tolerance", c.climb_tolerance},
                             {"trip_depth", c.trip_depth},
                             {"recover_time", c.recover_time},
                             {"recover_limit", c.recover_limit},
                             {"settle_time", c.settle_time},
                             {"blend_time", c.blend_time},
                             {"acceleration_filter", c.acceleration_filter},
                             {"max_acceleration", c.max_acceleration}})
    if (Status s = pos(n, v); !s) return s;
  for (double i : c.joint_inertia)
    if (Status s = pos("joint_inertia", i); !s) return s;
  if (!(c.body_inertia_coupling >= 0 && c.load_scale >= 0 && std::isfinite(c.body_inertia_coupling + c.load_scale)))
    return make_error(ErrorCode::OutOfRange, "body_inertia_coupling/load_scale", ">= 0", "negative or NaN");
  if (!(c.stance_inertia_scale >= 1 && std::isfinite(c.stance_inertia_scale)))
    return make_error(ErrorCode::OutOfRange, "stance_inertia_scale", ">= 1", std::to_string(c.stance_inertia_scale));
  if (!(c.payload > -c.robot.mass && std::isfinite(c.payload)))
    return make_error(ErrorCode::OutOfRange, "payload", "> -mass", std::to_string(c.payload));
  if (!(c.support_margin_x >= 0 && c.support_margin_y >= 0 && c.support_margin_x < 1 && c.support_margin_y < 1))
    return make_error(ErrorCode::OutOfRange, "support_margin_x/y", "in [0, 1)", "outside");
  if (!(c.shift_time >= 0 && c.shift_time < 10))
    return make_error(ErrorCode::OutOfRange, "shift_time", "in [0, 10) (0: off)", std::to_string(c.shift_time));
  if (!(c.joint_compliance >= 0 && c.joint_compliance <= 1))
    return make_error(ErrorCode::OutOfRange, "joint_compliance", "in [0, 1] (0: off)", std::to_string(c.joint_compliance));
  if (!(c.compliance_rates >= 0 && c.compliance_rates <= 1))
    return make_error(ErrorCode::OutOfRange, "compliance_rates", "in [0, 1]", std::to_string(c.compliance_rates));
  if (!(c.slip_tolerance >= 0 && c.slip_tolerance <= 0.1))
    return make_error(ErrorCode::OutOfRange, "slip_tolerance", "in [0, 0.1] m (0: off)", std::to_string(c.slip_tolerance));
  if (c.trip_depth < c.climb_tolerance)
    return make_error(ErrorCode::OutOfRange, "trip_depth", ">= climb_tolerance", std::to_string(c.trip_depth));
  if (!(c.acceleration_filter <= 1.0))
    return make_error(ErrorCode::OutOfRange, "acceleration_filter", "in (0, 1]", std::to_string(c.acceleration_filter));
  return {};
}

/// The harness's scalar parameters by name, for sweeps and command lines (`cmoe_benchmark
/// --harness name=value`): every double of HarnessConfig under its own name, and
/// `joint_inertia_scale`, which multiplies all six joint inertias. An unknown name is an
/// error naming the known ones; the value is checked with the rest by validate().
inline Status set_harness_parameter(HarnessConfig& c, const std::string& name, double value) {
  if (name == "joint_inertia_scale") {
    for (double& i : c.joint_inertia) i *= value;
    return {};
  }
  const std::pair<const char*, double*> fields[] = {{"physics_dt", &c.physics_dt},
                                                    {"stance_inertia_scale", &c.stance_inertia_scale},
                                                    {"body_inertia_coupling", &c.body_inertia_coupling},
                                                    {"load_scale", &c.load_scale},
                                                    {"payload", &c.payload},
                                                    {"com_height", &c.com_height},
                                                    {"gravity", &c.gravity},
                                                    {"contact_epsilon", &c.contact_epsilon},
                                                    {"lift_height", &c.lift_height},
                                                    {"support_epsilon", &c.support_epsilon},
                                                    {"climb_tolerance", &c.climb_tolerance},
                                                    {"trip_depth", &c.trip_depth},
                                                    {"recover_time", &c.recover_time},
                                                    {"recover_limit", &c.recover_limit},
                                                    {"support_margin_x", &c.support_margin_x},
                                                    {"support_margin_y", &c.support_margin_y},
                                                    {"settle_time", &c.settle_time},
                                                    {"blend_time", &c.blend_time},
                                                    {"shift_time", &c.shift_time},
                                                    {"slip_tolerance", &c.slip_tolerance},
                                                    {"joint_compliance", &c.joint_compliance},
                                                    {"compliance_rates", &c.compliance_rates},
                                                    {"acceleration_filter", &c.acceleration_filter},
                                                    {"max_acceleration", &c.max_acceleration},
                                                    {"thigh_radius", &c.thigh_radius},
                                                    {"shank_radius", &c.shank_radius},
                                                    {"pelvis_radius", &c.pelvis_radius},
                                                    {"penalised_clearance", &c.penalised_clearance}};
  std::string known = "joint_inertia_scale";
  for (const auto& [n, field] : fields) {
    if (name == n) {
      *field = value;
      return {};
    }
    known += std::string(", ") + n;
  }
  return make_error(ErrorCode::InvalidArgument, "harness parameter", "one of " + known, name);
}

/// What happened inside the harness, cumulative since the last reset (for tests and analysis).
struct HarnessEvents {
  Index touchdowns = 0;       ///< landings of a swinging foot (support switches)
  Index load_transfers = 0;   ///< stance passed to the other foot in double support
  Index lift_offs = 0;        ///< feet leaving the ground
  Index stumbles = 0;         ///< steps with a face hit
  Index trips = 0;            ///< face hits deeper than trip_depth
  Index partial_footholds = 0;  ///< touchdowns with 2 or 3 supporting sole points
  Index lost_footholds = 0;   ///< touchdowns with fewer than 2
  double max_slip = 0;       ///< the largest move of a pinned foot in one step (m)
  double total_slip = 0;     ///< summed over steps (m)
};

namespace detail {
// the convex hull of pts[0..n) (n <= 8), counter-clockwise, into hull; returns its size
inline int convex_hull(const std::array<Eigen::Vector2d, 8>& pts_in, int n, std::array<Eigen::Vector2d, 17>& hull) {
  if (n <= 0) return 0;
  std::array<Eigen::Vector2d, 8> pts = pts_in;
  for (int i = 1; i < n; ++i)  // insertion sort by (x, y); n <= 8
    for (int j = i; j > 0; --j) {
      const Eigen::Vector2d& a = pts[static_cast<std::size_t>(j)];
      const Eigen::Vector2d& b = pts[static_cast<std::size_t>(j - 1)];
      if (!(a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()))) break;
      std::swap(pts[static_cast<std::size_t>(j)], pts[static_cast<std::size_t>(j - 1)]);
    }
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  int k = 0;
  for (int i = 0; i < n; ++i) {  // monotone chain
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 1e-12) --k;
    hull[k++] = pts[i];
  }
  for (int i = n - 2, t = k + 1; i >= 0; --i) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], pts[i]) <= 1e-12) --k;
    hull[k++] = pts[i];
  }
  return std::max(1, k - 1);  // (the last point repeated the first)
}

// the vector from the nearest point of the convex polygon hull[0..m) (counter-clockwise, as
// convex_hull makes it) to p; zero inside
inline Eigen::Vector2d outside_convex(const std::array<Eigen::Vector2d, 17>& hull, int m, const Eigen::Vector2d& p) {
  if (m <= 0) return Eigen::Vector2d::Zero();
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  if (m >= 3) {
    bool inside = true;
    for (int i = 0; i < m && inside; ++i) inside = cross(hull[i], hull[(i + 1) % m], p) >= 0;
    if (inside) return Eigen::Vector2d::Zero();
  }
  Eigen::Vector2d best = p - hull[0];
  for (int i = 0; i < m; ++i) {
    const Eigen::Vector2d a = hull[i], b = hull[(i + 1) % m], ab = b - a;
    const double L2 = ab.squaredNorm();
    const double t = L2 > 0 ? std::clamp((p - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
    const Eigen::Vector2d d = p - (a + t * ab);
    if (d.squaredNorm() < best.squaredNorm()) best = d;
  }
  return best;
}

inline Eigen::Vector4d quat_of(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  Eigen::Vector4d v(q.w(), q.x(), q.y(), q.z());
  if (v(0) < 0) v = -v;
  return v;
}
}  // namespace detail

/// The kinematic harness (see the file comment). One instance is one robot on one terrain.
class KinematicHarness {
 public:
  explicit KinematicHarness(HarnessConfig c = {}) : c_(std::move(c)) {
    CMOE_ASSERT(validate(c_).ok(), "KinematicHarness: invalid HarnessConfig (check validate())");
    mass_ = c_.robot.mass + c_.payload;
    names_ = c_.robot.joint_names();
    cmd_ = FixedCommand{};
    for (Index i = 0; i < 12; ++i) {
      const JointSpec& j = c_.robot.joints[static_cast<std::size_t>(i)];
      cmd_.q(i) = j.default_position;
      cmd_.kp(i) = j.kp;
      cmd_.kd(i) = j.kd;
    }
    reset(ResetSpec{});
  }

  /// The terrain every query reads (shared between harnesses); null means flat ground at z = 0.
  /// Takes effect at the next reset.
  Status set_terrain(std::shared_ptr<const Heightfield> terrain) {
    if (terrain) {
      if (Status s = validate(*terrain); !s) return s;
    }
    terrain_ = std::move(terrain);
    return {};
  }
  /// As set_terrain for a heightfield the caller has already validated (many harnesses sharing
  /// one large terrain).
  void set_validated_terrain(std::shared_ptr<const Heightfield> terrain) noexcept { terrain_ = std::move(terrain); }
  const Heightfield* terrain() const noexcept { return terrain_.get(); }
  const HarnessConfig& config() const noexcept { return c_; }
  /// The legs' kinematics and the robot it simulates (for a controller that reads the model,
  /// sim/scripted_gait.hpp).
  const LegGeometry& leg_geometry() const noexcept { return c_.leg; }
  const RobotDescription& robot() const noexcept { return c_.robot; }
  /// Changes the payload (domain randomisation); takes effect at once.
  void set_payload(double kg) noexcept {
    if (std::isfinite(kg) && kg > -c_.robot.mass) mass_ = c_.robot.mass + kg;
  }
  double mass() const noexcept { return mass_; }

  // ---- the adapter contract ------------------------------------------------------------------
  std::vector<std::string> joint_names() const { return names_; }
  double physics_dt() const noexcept { return c_.physics_dt; }
  BasePose base_pose() const {
    BasePose p;
    p.position = base_p_;
    p.quat_wxyz = detail::quat_of(base_R_);
    return p;
  }
  BaseTwist base_twist() const {
    BaseTwist t;
    t.linear = base_R_.transpose() * base_v_;
    t.angular = base_w_;
    return t;
  }
  ImuSample imu() const {
    ImuSample s;
    s.angular_velocity = base_w_;
    s.linear_acceleration = base_R_.transpose() * (acc_ + Eigen::Vector3d(0, 0, c_.gravity));
    s.quat_wxyz = detail::quat_of(base_R_);
    return s;
  }
  void joint_positions(VectorRef<double> out) const noexcept { copy_out(q_, out); }
  void joint_velocities(VectorRef<double> out) const noexcept { copy_out(qd_, out); }
  void joint_torques(VectorRef<double> out) const noexcept { copy_out(tau_, out); }
  Index n_feet() const noexcept { return 2; }
  FootContact foot(Index i) const {
    const std::size_t k = i == 0 ? 0 : 1;
    FootContact f;
    f.position = foot_p_[k];
    f.quat_wxyz = detail::quat_of(foot_R_[k]);
    f.velocity = foot_v_[k];
    f.contact_force = force_[k];
    f.sole_points = sole_[k];
    f.contact = pin_[k].active;
    return f;
  }
  Index illegal_contacts() const noexcept { return illegal_; }
  /// |F| on the left knee, right knee, left hip, right hip.
  void penalised_contacts(std::vector<double>& out) const { out.assign(penalised_.begin(), penalised_.end()); }
  double terrain_height(double x, double y) const noexcept {
    return terrain_ ? static_cast<double>(height_bilinear(*terrain_, x, y)) : 0.0;
  }
  void set_joint_command(const JointCommand& c) {
    if (c.q.size() != 12 || c.qd.size() != 12 || c.kp.size() != 12 || c.kd.size() != 12 || c.tau_ff.size() != 12)
      return;  // a malformed command is ignored; the previous one holds
    // (a NaN or Inf anywhere makes its product with 0, and so the sum, NaN)
    if (!std::isfinite(((c.q.array() + c.qd.array() + c.kp.array() + c.kd.array() + c.tau_ff.array()) * 0.0).sum()))
      return;
    cmd_.q = c.q;  // (fixed-size copies: this runs every physics step)
    cmd_.qd = c.qd;
    cmd_.kp = c.kp;
    cmd_.kd = c.kd;
    cmd_.tau_ff = c.tau_ff;
  }
  void apply_base_force(const Eigen::Vector3d& f) noexcept {
    if (f.allFinite()) ext_force_ += f;
  }

  void reset(const ResetSpec& r) {
    for (Index i = 0; i < 12; ++i) {
      const std::size_t k = static_cast<std::size_t>(i);
      const JointSpec& j = c_.robot.joints[k];
      q_[k] = r.q.size() == 12 && std::isfinite(r.q(i)) ? std::clamp(r.q(i), j.lower, j.upper) : j.default_position;
      qd_[k] = r.qd.size() == 12 && std::isfinite(r.qd(i)) ? r.qd(i) : 0.0;
      tau_[k] = 0.0;
    }
    events_ = HarnessEvents{};
    tip_.setZero();
    tip_v_.setZero();
    ext_force_.setZero();
    acc_.setZero();
    acc_kin_.setZero();
    illegal_ = 0;
    trip_ = false;
    penalised_.fill(0.0);
    stumble_.fill(false);
    const double x = std::isfinite(r.x) ? r.x : 0.0, y = std::isfinite(r.y) ? r.y : 0.0;
    const double yaw = std::isfinite(r.yaw) ? r.yaw : 0.0;
    forward_kinematics();
    // stand: the foot that needs the higher pelvis rests flat on the terrain and supports
    const Eigen::Matrix3d Ryaw = detail::rot_z(yaw);
    double best_z = -1e300;
    for (int k = 0; k < 2; ++k) {
      double top = -1e300;
      for (const auto& s : legs_[static_cast<std::size_t>(k)].sole) {
        const Eigen::Vector3d w = Ryaw * s;
        top = std::max(top, terrain_height(x + w.x(), y + w.y()) - w.z());
      }
      if (top > best_z) {
        best_z = top;
        stance_ = k;
      }
    }
    base_p_ = Eigen::Vector3d(x, y, best_z);
    base_R_ = Ryaw;
    pin_[0].active = pin_[1].active = false;
    blend_fresh_ = true;
    pin_foot(stance_, true);
    tip_pivot_ = pin_[static_cast<std::size_t>(stance_)].p;
    place_base();
    feet_from_base(true);
    // the other foot is pinned too if it touches the ground
    const std::size_t o = static_cast<std::size_t>(1 - stance_);
    if (sole_height(o) <= c_.contact_epsilon) {
      pin_foot(1 - stance_, false);
      place_base();
      feet_from_base(true);
    }
    prev_base_p_ = base_p_;
    prev_base_R_ = base_R_;
    base_v_.setZero();
    if (r.base_linear_velocity.allFinite()) {
      base_v_ = r.base_linear_velocity;
      tip_v_ = r.base_linear_velocity.head<2>();  // a moving start is a push on the support
    }
    base_w_.setZero();
    prev_kin_v_.setZero();
    kin_stance_ = -1;
    fresh_ = true;
    update_contacts();
  }

  void step() {
    const double dt = c_.physics_dt;
    integrate_joints(dt);
    forward_kinematics();
    settle_feet(dt);
    update_tipping(dt);
    place_base(true);
    if (c_.joint_compliance > 0 && double_support() && comply_joints(dt)) {
      forward_kinematics();
      place_base();
    }
    // base velocities by finite differences of the pose
    const Eigen::Vector3d v = (base_p_ - prev_base_p_) / dt;
    base_w_ = detail::rotation_log(prev_base_R_.transpose() * base_R_) / dt;
    if (!base_w_.allFinite()) base_w_.setZero();
    if (!fresh_) acc_ += c_.acceleration_filter * ((v - base_v_) / dt - acc_);  // base_v_: the last step's
    // the ZMP reads the acceleration the joints give the CoM over the stance foot, J qd
    // differentiated (continuous where the pelvis pose is not: support switches, blends)
    {
      Eigen::Matrix<double, 3, 6> Jc, Jw;
      com_jacobian(stance_, Jc, Jw);
      Eigen::Matrix<double, 6, 1> qd;
      for (int i = 0; i < 6; ++i) qd(i) = qd_[static_cast<std::size_t>(6 * stance_ + i)];
      // and the stance foot's own turn as it settles (the joints' rates then largely make up
      // for it: the two together are the body's motion)
      const Pin& sp = pin_[static_cast<std::size_t>(stance_)];
      const Eigen::Vector3d ck = kin_p_ + kin_R_ * Eigen::Vector3d(0, 0, c_.com_height);
      const Eigen::Vector3d vk = Jc * qd + sp.w.cross(ck - sp.p);
      if (!fresh_ && stance_ == kin_stance_) acc_kin_ += c_.acceleration_filter * ((vk - prev_kin_v_) / dt - acc_kin_);
      prev_kin_v_ = vk;
      kin_stance_ = stance_;
    }
    fresh_ = false;
    base_v_ = v;
    prev_base_p_ = base_p_;
    prev_base_R_ = base_R_;
    feet_from_base(false);
    update_support_phase();
    update_contacts();
    ext_force_.setZero();
  }

  // ---- harness-only introspection --------------------------------------------------------------
  /// The foot whose pin places the pelvis (the one carrying most of the load).
  int stance_foot() const noexcept { return stance_; }
  bool double_support() const noexcept { return pin_[0].active && pin_[1].active; }
  const HarnessEvents& events() const noexcept { return events_; }
  /// The tipping tilt (rad).
  double tip_angle() const noexcept {
    return tip_.norm() / pendulum_height();
  }
  /// The tipping displacement of the CoM (world xy, m) and the zero-moment point's distance
  /// outside the support polygon in the last step (zero inside).
  Eigen::Vector2d tip_displacement() const noexcept { return tip_; }
  /// The tipping displacement's rate (world xy, m/s).
  Eigen::Vector2d tip_velocity() const noexcept { return tip_v_; }
  Eigen::Vector2d zmp_excess() const noexcept { return zmp_excess_; }
  /// The corners of the support polygon (world xy; see support_margin_x/y); returns how many.
  int support_polygon(std::array<Eigen::Vector2d, 8>& corners) const { return support_points(corners); }
  /// The zero-moment point of the last step (world xy).
  Eigen::Vector2d zmp() const noexcept { return zmp_; }
  /// Where foot k is pinned (foot frame origin and orientation, world), false when it is not
  /// on the ground. The pin is where the foot rests; foot() is where its leg puts it.
  bool foot_pin(int k, Eigen::Vector3d& p, Eigen::Matrix3d& R) const noexcept {
    const Pin& pin = pin_[k == 0 ? 0 : 1];
    p = pin.p;
    R = pin.R;
    return pin.active;
  }
  /// Leg 1's weight in the double-support blend of the pelvis pose (it moves towards the
  /// lever rule's share over `shift_time`).
  double blend_weight() const noexcept { return w1_; }
  /// Seconds since foot k was pinned (0 where it is not; 1e9 for a foot laid flat at a reset).
  double pin_age(int k) const noexcept {
    const Pin& pin = pin_[k == 0 ? 0 : 1];
    return pin.active ? pin.age : 0.0;
  }
  /// The leg frames (base frame) of foot k, from the last step.
  const LegFrames& leg_frames(int k) const noexcept { return legs_[k == 0 ? 0 : 1]; }
  /// The static joint torques gravity puts on the supporting legs at the current pose.
  void gravity_load(std::array<double, 12>& out) const { load_and_inertia(out, nullptr); }
  /// The joint-space model the harness integrates: per leg the 6 x 6 inertia (body and joints)
  /// and the gravity load, so that H q'' = tau - load (for an oracle controller).
  void joint_space_model(std::array<Eigen::Matrix<double, 6, 6>, 2>& H, std::array<double, 12>& load) const {
    load_and_inertia(load, &H);
    for (auto& h : H)
      for (int i = 0; i < 6; ++i) h(i, i) += c_.joint_inertia[static_cast<std::size_t>(i)];
  }

 private:
  struct Pin {
    bool active = false;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  ///< foot frame origin (world)
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity(), rest = Eigen::Matrix3d::Identity();
    std::array<bool, 4> supported{{true, true, true, true}};
    int n_support = 4;
    double age = 0;  ///< seconds since pinned
    double sole_z = 0;  ///< the surface it rests on
    Eigen::Vector3d w = Eigen::Vector3d::Zero();  ///< its angular velocity while it settles
  };

  static void copy_out(const std::array<double, 12>& v, VectorRef<double> out) noexcept {
    const Index n = std::min<Index>(12, out.size());
    for (Index i = 0; i < n; ++i) out(i) = v[static_cast<std::size_t>(i)];
  }
  Eigen::Vector3d com() const { return base_p_ + base_R_ * Eigen::Vector3d(0, 0, c_.com_height); }

  void forward_kinematics() {
    double sq[12], cq[12];
    detail::sincos_block<16>(q_.data(), 12, sq, cq);  // both legs' angles side by side
    leg_forward_kinematics(c_.leg, +1, &sq[0], &cq[0], legs_[0]);
    leg_forward_kinematics(c_.leg, -1, &sq[6], &cq[6], legs_[1]);
  }

  // the load share each foot carries (lever rule along the line between the pinned feet)
  std::array<double, 2> load_share() const {
    std::array<double, 2> w{0.0, 0.0};
    const std::size_t s = static_cast<std::size_t>(stance_), o = 1 - s;
    w[s] = 1.0;
    if (pin_[o].active) {
      const Eigen::Vector2d ps = pin_[s].p.head<2>(), po = pin_[o].p.head<2>(), c = com().head<2>();
      const double L2 = (po - ps).squaredNorm();
      const double t = L2 > 1e-9 ? std::clamp((c - ps).dot(po - ps) / L2, 0.0, 1.0) : 0.5;
      w[s] = 1.0 - t;
      w[o] = t;
    }
    return w;
  }

  // with foot k held, joint i turning by dq turns the body by -dq about its axis a_i, so the
  // CoM moves by -a_i x (c - p_i) dq
  // (on the pose the joints give: the tipping is the whole body turning about its support)
  void com_jacobian(int k, Eigen::Matrix<double, 3, 6>& Jc, Eigen::Matrix<double, 3, 6>& Jw) const {
    const LegFrames& L = legs_[static_cast<std::size_t>(k)];
    const Eigen::Vector3d c = kin_p_ + kin_R_ * Eigen::Vector3d(0, 0, c_.com_height);
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector3d a = kin_R_ * L.joint_axis[static_cast<std::size_t>(i)];
      const Eigen::Vector3d r = c - (kin_p_ + kin_R_ * L.joint_point[static_cast<std::size_t>(i)]);
      Jc.col(i) = -a.cross(r);
      Jw.col(i) = -a;
    }
  }
  // gravity's load on the supporting legs' joints, and their share of the body's inertia
  void load_and_inertia(std::array<double, 12>& load, std::array<Eigen::Matrix<double, 6, 6>, 2>* inertia) const {
    load.fill(0.0);
    const std::array<double, 2> w = load_share();
    for (int k = 0; k < 2; ++k) {
      const double wk = w[static_cast<std::size_t>(k)];
      if (inertia) (*inertia)[static_cast<std::size_t>(k)].setZero();
      if (wk <= 0) continue;
      Eigen::Matrix<double, 3, 6> Jc, Jw;
      com_jacobian(k, Jc, Jw);
      for (int i = 0; i < 6; ++i)
        if (c_.ankle_load || i < 4)
          load[static_cast<std::size_t>(6 * k + i)] = c_.load_scale * wk * mass_ * c_.gravity * Jc(2, i);
      if (inertia) {
        auto& H = (*inertia)[static_cast<std::size_t>(k)];
        if (c_.body_inertia_coupling > 0) {
          const Eigen::Matrix3d Ib = kin_R_ * c_.body_inertia.asDiagonal() * kin_R_.transpose();
          H = c_.body_inertia_coupling * wk * (mass_ * Jc.transpose() * Jc + Jw.transpose() * Ib * Jw);
        }
        for (int i = 0; i < 6; ++i)
          H(i, i) += wk * (c_.stance_inertia_scale - 1.0) * c_.joint_inertia[static_cast<std::size_t>(i)];
      }
    }
  }

  void integrate_joints(double dt) {
    std::array<double, 12> load{};
    std::array<Eigen::Matrix<double, 6, 6>, 2> body;
    load_and_inertia(load, &body);
    for (int k = 0; k < 2; ++k) {
      Eigen::Matrix<double, 6, 6> H = body[static_cast<std::size_t>(k)];
      Eigen::Matrix<double, 6, 1> rhs;
      for (int i = 0; i < 6; ++i) {
        const std::size_t ii = static_cast<std::size_t>(6 * k + i);
        const JointSpec& j = c_.robot.joints[ii];
        const Index ic = static_cast<Index>(ii);
        double t = cmd_.kp(ic) * (cmd_.q(ic) - q_[ii]) + cmd_.kd(ic) * (cmd_.qd(ic) - qd_[ii]) + cmd_.tau_ff(ic);
        t = std::clamp(t, -j.effort_limit, j.effort_limit);
        tau_[ii] = t;
        H(i, i) += c_.joint_inertia[static_cast<std::size_t>(i)];
        rhs(i) = t - load[ii];
      }
      Eigen::Matrix<double, 6, 1> qdd;
      if (c_.body_inertia_coupling > 0) qdd = H.ldlt().solve(rhs);
      else qdd = rhs.cwiseQuotient(H.diagonal());  // independent joints: H is diagonal
      for (int i = 0; i < 6; ++i) {
        const std::size_t ii = static_cast<std::size_t>(6 * k + i);
        const JointSpec& j = c_.robot.joints[ii];
        double v = qd_[ii] + dt * (std::isfinite(qdd(i)) ? qdd(i) : 0.0);
        v = std::clamp(v, -j.velocity_limit, j.velocity_limit);
        double p = q_[ii] + dt * v;
        if (p < j.lower) {
          p = j.lower;
          v = std::max(v, 0.0);
        } else if (p > j.upper) {
          p = j.upper;
          v = std::min(v, 0.0);
        }
        q_[ii] = p;
        qd_[ii] = v;
      }
    }
  }

  // the orientation a foot at `fp` with heading `yaw` rests in on the terrain: level, or the
  // plane of a slope when its four sole points fit one
  Eigen::Matrix3d resting_rotation(const Eigen::Vector3d& fp, double yaw) const {
    const Eigen::Matrix3d Ryaw = detail::rot_z(yaw);
    std::array<double, 4> h{};
    for (std::size_t s = 0; s < 4; ++s) {
      const Eigen::Vector3d p = Ryaw * c_.leg.sole_points[s];
      h[s] = terrain_height(fp.x() + p.x(), fp.y() + p.y());
    }
    // back 0, 1; front 2, 3; right 0, 2; left 1, 3
    const double lx = c_.leg.sole_points[2].x() - c_.leg.sole_points[0].x();
    const double ly = c_.leg.sole_points[1].y() - c_.leg.sole_points[0].y();
    const double gx = 0.5 * ((h[2] + h[3]) - (h[0] + h[1])) / lx;
    const double gy = 0.5 * ((h[1] + h[3]) - (h[0] + h[2])) / ly;
    const double resid = std::abs(h[0] - h[1] - h[2] + h[3]);
    if (resid < 0.01 && std::abs(gx) < 0.6 && std::abs(gy) < 0.6)
      return Ryaw * detail::rot_y(-std::atan(gx)) * detail::rot_x(std::atan(gy));
    return Ryaw;
  }

  // which sole points of pin k rest on the terrain, and the surface height under them
  void update_support(Pin& pin) const {
    int n = 0;
    double z = -1e300;
    for (std::size_t s = 0; s < 4; ++s) {
      const Eigen::Vector3d w = pin.p + pin.R * c_.leg.sole_points[s];
      const double g = terrain_height(w.x(), w.y());
      pin.supported[s] = (w.z() - g) <= c_.support_epsilon;
      if (pin.supported[s]) {
        ++n;
        z = std::max(z, g);
      }
    }
    pin.n_support = n;
    if (n > 0) pin.sole_z = z;
  }

  // pins foot k where it is now, raised out of the terrain if it sank in (at reset: put on the
  // surface, the highest point under its sole)
  void pin_foot(int k, bool lay_flat) {
    Pin& pin = pin_[static_cast<std::size_t>(k)];
    const LegFrames& L = legs_[static_cast<std::size_t>(k)];
    const Eigen::Vector3d fp = base_p_ + base_R_ * L.foot;
    const Eigen::Matrix3d fR = base_R_ * L.foot_rotation;
    pin.active = true;
    pin.w.setZero();
    pin.age = lay_flat ? 1e9 : 0.0;
    pin.rest = resting_rotation(fp, std::atan2(fR(1, 0), fR(0, 0)));
    pin.R = fR;  // as it is; it settles onto the surface (settle_feet)
    pin.p = fp;
    double sink = -1e300;
    for (std::size_t s = 0; s < 4; ++s) {
      const Eigen::Vector3d w = pin.p + pin.R * c_.leg.sole_points[s];
      sink = std::max(sink, terrain_height(w.x(), w.y()) - w.z());
    }
    if (lay_flat || sink > 0) pin.p.z() += sink;
    update_support(pin);
  }

  // under load a pinned foot settles onto the surface (turning about its origin)
  void settle_feet(double dt) {
    for (Pin& pin : pin_) {
      if (!pin.active) continue;
      pin.age += dt;
      pin.w.setZero();
      const Eigen::Vector3d d = detail::rotation_log(pin.rest * pin.R.transpose());
      const double angle = d.norm();
      if (angle < 1e-9) continue;
      const double step = std::min(angle, angle * dt / c_.settle_time);
      const Eigen::Vector3d axis = d / angle;
      pin.R = Eigen::AngleAxisd(step, axis).toRotationMatrix() * pin.R;
      pin.w = axis * (step / dt);
      update_support(pin);
    }
  }

  // the pelvis pose that pin k implies for the current joint angles
  void pose_from_pin(int k, Eigen::Vector3d& p, Eigen::Matrix3d& R) const {
    const Pin& pin = pin_[static_cast<std::size_t>(k)];
    const LegFrames& L = legs_[static_cast<std::size_t>(k)];
    R = pin.R * L.foot_rotation.transpose();
    p = pin.p - R * L.foot;
  }

  // (`advance`: once per physics step, the blend's weight moves towards its target)
  // The tipping pendulum's length: the untipped pose's CoM (the pose the joints give) above
  // the stance sole, at least 0.3 m.
  double pendulum_height() const noexcept {
    return std::max(0.3, (kin_p_ + kin_R_ * Eigen::Vector3d(0, 0, c_.com_height)).z() -
                             pin_[static_cast<std::size_t>(stance_)].sole_z);
  }

  void place_base(bool advance = false) {
    Eigen::Vector3d pb;
    Eigen::Matrix3d Rb;
    pose_from_pin(stance_, pb, Rb);
    const std::size_t o = static_cast<std::size_t>(1 - stance_);
    if (pin_[o].active) {
      // the closed chain, unilateral: the leg that holds the pelvis higher carries it and the
      // other foot rises off the ground; legs that agree share the load (their answers blended
      // by the lever rule, a newly pinned foot taking its share over blend_time)
      // (symmetric in the two feet, and continuous: the weight moves from the lever-rule
      // share towards the higher leg as the two disagree, reaching it all at a disagreement
      // of contact_epsilon)
      Eigen::Vector3d p0, p1;
      Eigen::Matrix3d R0, R1;
      pose_from_pin(0, p0, R0);
      pose_from_pin(1, p1, R1);
      const std::array<double, 2> share = load_share();
      const double s0 = share[0] * std::min(1.0, pin_[0].age / c_.blend_time);
      const double s1 = share[1] * std::min(1.0, pin_[1].age / c_.blend_time);
      const double base1 = s0 + s1 > 1e-12 ? s1 / (s0 + s1) : 0.5;
      const double target = std::clamp(base1 + (p1.z() - p0.z()) / c_.contact_epsilon, 0.0, 1.0);
      if (blend_fresh_ || !(c_.shift_time > 0)) {
        w1_ = target;
      } else if (advance) {
        const double rate = c_.physics_dt / c_.shift_time;
        w1_ += std::clamp(target - w1_, -rate, rate);
      }
      blend_fresh_ = false;
      const double w1 = w1_;
      pb = (1.0 - w1) * p0 + w1 * p1;
      const Eigen::Quaterniond qa(R0), qb(R1);
      Rb = qa.slerp(w1, qb).toRotationMatrix();
    }
    kin_p_ = pb;  // the pose the joints alone give (loads and the ZMP read it)
    kin_R_ = Rb;
    const double n = tip_.norm();
    if (n > 1e-12) {  // about the pivot where the tipping began (it stays while it lasts)
      const double zc = pendulum_height();
      const Eigen::Vector3d axis = Eigen::Vector3d(-tip_.y(), tip_.x(), 0.0) / n;  // z x d
      const Eigen::Matrix3d Rt = Eigen::AngleAxisd(n / zc, axis).toRotationMatrix();
      pb = tip_pivot_ + Rt * (pb - tip_pivot_);
      Rb = Rt * Rb;
    }
    base_p_ = pb;
    base_R_ = Rb;
  }

  // the closed chain in the joints: from the pose the blend gives, each pinned leg's joints
  // move its foot joint_compliance of the way to its pin sideways and in orientation (damped
  // least squares on the leg's 6 x 6 Jacobian, the foot's height below the pelvis kept: the
  // height stays the blend's, which rests the pelvis on the higher leg and lets the other
  // foot rise). The joints move within their limits (position, and velocity over the step),
  // and their rates take up compliance_rates of the move; what the joints cannot take slides
  // the foot. Returns whether a joint moved.
  bool comply_joints(double dt) {
    bool moved = false;
    for (std::size_t k = 0; k < 2; ++k) {
      const Pin& pin = pin_[k];
      if (!pin.active) continue;
      const LegFrames& L = legs_[k];
      Eigen::Vector3d ep = pin.p - (kin_p_ + kin_R_ * L.foot);  // world
      ep.z() = 0.0;  // the height is the blend's (the pelvis rests on the higher leg)
      Eigen::Matrix<double, 6, 1> target;
      target.head<3>() = kin_R_.transpose() * ep;
      target.tail<3>() = detail::rotation_log(kin_R_.transpose() * pin.R * L.foot_rotation.transpose());
      target *= c_.joint_compliance;
      if (!(target.squaredNorm() > 1e-18)) continue;
      // each joint's move is bounded by its position limits and by its velocity limit over
      // the step, its own rate included; a joint the solve would take past a bound is held
      // there and the others take up the rest (an active set: the limited joints' columns
      // leave the least-squares problem). What the joints cannot take slides the foot.
      Eigen::Matrix<double, 6, 1> lo, hi;
      for (std::size_t i = 0; i < 6; ++i) {
        const std::size_t ii = 6 * k + i;
        const JointSpec& j = c_.robot.joints[ii];
        const double limit = j.velocity_limit * dt;
        hi(static_cast<Index>(i)) = std::max(0.0, std::min(limit - dt * qd_[ii], j.upper - q_[ii]));
        lo(static_cast<Index>(i)) = std::min(0.0, std::max(-limit - dt * qd_[ii], j.lower - q_[ii]));
      }
      const Eigen::Matrix<double, 6, 6> J = foot_jacobian(L);
      Eigen::Matrix<double, 6, 1> dq = Eigen::Matrix<double, 6, 1>::Zero();
      std::array<bool, 6> held{};
      bool solved = true;
      for (int pass = 0; pass < 6; ++pass) {
        Eigen::Matrix<double, 6, 6> Jf = J;
        Eigen::Matrix<double, 6, 1> fixed = Eigen::Matrix<double, 6, 1>::Zero();
        for (int i = 0; i < 6; ++i)
          if (held[static_cast<std::size_t>(i)]) {
            Jf.col(i).setZero();
            fixed(i) = dq(i);
          }
        Eigen::Matrix<double, 6, 6> A = Jf * Jf.transpose();
        A.diagonal().array() += kComplianceDamping;
        // J J^T plus the damping is positive definite: Cholesky, no pivoting needed
        const Eigen::Matrix<double, 6, 1> d = Jf.transpose() * A.llt().solve(target - J * fixed);
        if (!d.allFinite()) {
          solved = false;
          break;
        }
        bool clamped = false;
        for (int i = 0; i < 6; ++i) {
          if (held[static_cast<std::size_t>(i)]) continue;
          dq(i) = d(i);
          if (d(i) > hi(i) || d(i) < lo(i)) {
            dq(i) = std::clamp(d(i), lo(i), hi(i));
            held[static_cast<std::size_t>(i)] = true;
            clamped = true;
          }
        }
        if (!clamped) break;
      }
      if (!solved) continue;
      for (std::size_t i = 0; i < 6; ++i) {
        const std::size_t ii = 6 * k + i;
        const JointSpec& j = c_.robot.joints[ii];
        const double q = std::clamp(q_[ii] + dq(static_cast<Index>(i)), j.lower, j.upper);
        qd_[ii] = std::clamp(qd_[ii] + c_.compliance_rates * (q - q_[ii]) / dt, -j.velocity_limit, j.velocity_limit);
        q_[ii] = q;
      }
      moved = true;
    }
    return moved;
  }

  // the support polygon's corners: the supporting sole points of the pinned feet, widened by
  // the support margins
  int support_points(std::array<Eigen::Vector2d, 8>& pts) const {
    int n = 0;
    const double cx = 0.5 * (c_.leg.sole_points[0].x() + c_.leg.sole_points[2].x());
    for (const Pin& pin : pin_)
      if (pin.active)
        for (std::size_t s = 0; s < 4; ++s)
          if (pin.supported[s]) {
            Eigen::Vector3d q = c_.leg.sole_points[s];
            q.x() += q.x() >= cx ? c_.support_margin_x : -c_.support_margin_x;
            q.y() += q.y() >= 0 ? c_.support_margin_y : -c_.support_margin_y;
            pts[static_cast<std::size_t>(n++)] = (pin.p + pin.R * q).head<2>();
          }
    return n;
  }

  void update_tipping(double dt) {
    std::array<Eigen::Vector2d, 8> pts{};
    const int n = support_points(pts);
    const Eigen::Vector3d c = com();
    // the pendulum's height: the CoM of the pose the joints give (the untipped body), the
    // length place_base turns the tilt with, so that the tilt and its cap do not feed back
    // into the height that scales them
    const double zc = pendulum_height();
    const double w2 = c_.gravity / zc, w = std::sqrt(w2);
    const Eigen::Vector2d fext = ext_force_.head<2>() / mass_;
    // single support: the acceleration the stance leg's joints give the CoM. Double support
    // is quasi-static (the legs' answers are blended, their joint rates are not the body's),
    // so there only external forces move the zero-moment point
    Eigen::Vector2d a = double_support() ? Eigen::Vector2d::Zero() : Eigen::Vector2d(acc_kin_.head<2>());
    if (a.norm() > c_.max_acceleration) a *= c_.max_acceleration / a.norm();
    const Eigen::Vector2d zmp = c.head<2>() - tip_ - (zc / c_.gravity) * (a - fext);
    std::array<Eigen::Vector2d, 17> hull;
    const int m = detail::convex_hull(pts, n, hull);
    const Eigen::Vector2d e = detail::outside_convex(hull, m, zmp + tip_);
    const Eigen::Vector2d ec = detail::outside_convex(hull, m, zmp + tip_ + tip_v_ / w);
    zmp_ = zmp;
    zmp_excess_ = e;
    tip_v_ += dt * fext;
    if (ec.squaredNorm() == 0.0 && e.squaredNorm() == 0.0 && tip_.norm() / zc < c_.recover_limit) {
      tip_v_ = -tip_ / c_.recover_time;  // the ankle strategy pulls back
      // recovering, the body turns about the foot it stands on now (a pivot left behind on an
      // earlier foot would move the stance foot as the last of the tilt decays)
      tip_pivot_ = pin_[static_cast<std::size_t>(stance_)].p;
    } else {
      tip_v_ += dt * w2 * e;
    }
    tip_ += dt * tip_v_;
    if (tip_.norm() < 1e-9) tip_pivot_ = pin_[static_cast<std::size_t>(stance_)].p;  // not tipping
    const double cap = 2.0 * zc;
    if (tip_.norm() > cap) {  // lying on the ground: the fall is over
      tip_ *= cap / tip_.norm();
      tip_v_.setZero();
    }
    if (!tip_.allFinite() || !tip_v_.allFinite()) {
      tip_.setZero();
      tip_v_.setZero();
    }
  }

  double sole_height(std::size_t k) const {  // the lowest sole point above the terrain
    double h = 1e300;
    for (const auto& s : sole_[k]) h = std::min(h, s.z() - terrain_height(s.x(), s.y()));
    return h;
  }

  // feet from the pelvis; pinned feet that the blend moved have slipped: their pins follow
  void feet_from_base(bool at_reset) {
    const double dt = c_.physics_dt;
    for (std::size_t k = 0; k < 2; ++k) {
      const LegFrames& L = legs_[k];
      const Eigen::Vector3d p = base_p_ + base_R_ * L.foot;
      foot_v_[k] = at_reset ? Eigen::Vector3d::Zero() : Eigen::Vector3d((p - foot_p_[k]) / dt);
      foot_p_[k] = p;
      foot_R_[k] = base_R_ * L.foot_rotation;
      for (std::size_t s = 0; s < 4; ++s) {
        prev_sole_[k][s] = at_reset ? Eigen::Vector3d(base_p_ + base_R_ * L.sole[s]) : sole_[k][s];
        sole_[k][s] = base_p_ + base_R_ * L.sole[s];
      }
      Pin& pin = pin_[k];
      if (pin.active && !at_reset) {
        // what the blend of two disagreeing legs moves a pinned foot sideways is slip; the pin
        // follows it. Upwards the foot is lifting (released in update_support_phase); the pin
        // itself never rises or sinks.
        const double slip = follow_sideways(pin, p);
        events_.max_slip = std::max(events_.max_slip, slip);
        events_.total_slip += slip;
      }
    }
  }

  // lift-off, touchdown, face hits and the stance hand-over
  void update_support_phase() {
    stumble_.fill(false);
    for (std::size_t k = 0; k < 2; ++k) {
      Pin& pin = pin_[k];
      if (pin.active) {
        // a pinned foot lifts off when the legs put it clear above its pin (the stance passes
        // to the other)
        const std::size_t other = 1 - k;
        const double weight = k == 1 ? w1_ : 1.0 - w1_;  // the leg's part in the pelvis pose
        if (pin_[other].active && pin.age >= c_.blend_time && foot_p_[k].z() - pin.p.z() > c_.lift_height &&
            (!(c_.shift_time > 0) || weight <= kLiftWeight)) {
          pin.active = false;
          ++events_.lift_offs;
          if (static_cast<int>(k) == stance_) hand_over(static_cast<int>(other));
        }
        continue;
      }
      // a free foot: sweep its sole from the last step for the deepest penetration
      double depth = -1e300;
      // enough sub-samples that no point moves more than half a cell between two
      double travel = 0;
      for (std::size_t s = 0; s < 4; ++s) travel = std::max(travel, (sole_[k][s] - prev_sole_[k][s]).head<2>().norm());
      const double cell = terrain_ ? terrain_->horizontal_scale : 0.05;
      const int sub = std::clamp(static_cast<int>(std::ceil(travel / (0.5 * cell))), 1, 16);
      for (int i = 1; i <= sub; ++i) {
        const double t = static_cast<double>(i) / sub;
        for (std::size_t s = 0; s < 4; ++s) {
          const Eigen::Vector3d x = prev_sole_[k][s] + t * (sole_[k][s] - prev_sole_[k][s]);
          depth = std::max(depth, terrain_height(x.x(), x.y()) - x.z());
        }
      }
      if (depth > c_.climb_tolerance) {
        face_hit(k, depth);
      } else if (depth > -c_.contact_epsilon && foot_v_[k].z() <= 0.05) {
        land(k);
      }
    }
    // the stance passes to the other pinned foot when it carries most of the load
    const std::size_t o = static_cast<std::size_t>(1 - stance_);
    if (pin_[o].active && load_share()[o] > 0.6) {
      hand_over(static_cast<int>(o));
      ++events_.load_transfers;
    }
  }

  void face_hit(std::size_t k, double depth) {
    stumble_[k] = true;
    ++events_.stumbles;
    if (depth > c_.trip_depth) {
      ++events_.trips;
      trip_ = true;
    }
  }

  // foot k lands: pinned where it is; it takes the stance when it carries most of the load
  void land(std::size_t k) {
    const Eigen::Vector3d p_before = base_p_;
    const Eigen::Matrix3d R_before = base_R_;
    // double support begins with the pelvis on the leg that stood (the new foot carries nothing)
    if (pin_[static_cast<std::size_t>(stance_)].active) {
      w1_ = stance_ == 1 ? 1.0 : 0.0;
      blend_fresh_ = false;
    }
    pin_foot(static_cast<int>(k), false);
    ++events_.touchdowns;
    const Pin& pin = pin_[k];
    if (pin.n_support < 2) ++events_.lost_footholds;
    else if (pin.n_support < 4) ++events_.partial_footholds;
    if (!pin_[static_cast<std::size_t>(stance_)].active) hand_over(static_cast<int>(k));
    else place_base();
    // the pin raised the foot by at most climb_tolerance: a correction, not motion, so the
    // previous pose moves with it and no velocity comes of it
    const Eigen::Matrix3d dR = base_R_ * R_before.transpose();
    prev_base_p_ = base_p_ + dR * (prev_base_p_ - p_before);
    prev_base_R_ = dR * prev_base_R_;
  }

  // stance passes to pinned foot k; the tipping pivot moves with it, the pelvis does not
  // (the blend is symmetric in the feet and the tipping keeps its pivot: no jump)
  void hand_over(int k) {
    stance_ = k;
    if (!pin_[static_cast<std::size_t>(1 - k)].active || tip_.norm() < 1e-9) tip_pivot_ = pin_[static_cast<std::size_t>(k)].p;
    place_base();
    feet_from_base_no_slip();
  }
  void feet_from_base_no_slip() {
    for (std::size_t k = 0; k < 2; ++k) {
      const LegFrames& L = legs_[k];
      foot_p_[k] = base_p_ + base_R_ * L.foot;
      foot_R_[k] = base_R_ * L.foot_rotation;
      for (std::size_t s = 0; s < 4; ++s) sole_[k][s] = base_p_ + base_R_ * L.sole[s];
      // a pinned foot follows its leg sideways (not counted as slip: the hand-over moved the
      // base); it does not rise or sink with it, nor turn: the disagreement of the two legs
      // stays a lift (released by lift_height), it is not written into where the foot rests
      if (pin_[k].active) (void)follow_sideways(pin_[k], foot_p_[k]);
    }
  }
  // the pin follows the foot at p sideways (beyond slip_tolerance); how far it moved (m)
  double follow_sideways(Pin& pin, const Eigen::Vector3d& p) const {
    if (!(c_.slip_tolerance > 0)) {
      const double moved = (p - pin.p).head<2>().norm();
      pin.p.head<2>() = p.head<2>();
      return moved;
    }
    const Eigen::Vector2d off = (p - pin.p).head<2>();
    const double n = off.norm(), moved = n - c_.slip_tolerance;
    if (!(moved > 0)) return 0.0;
    pin.p.head<2>() += off * (moved / n);
    return moved;
  }

  void update_contacts() {
    const std::array<double, 2> w = load_share();
    Eigen::Vector3d F = mass_ * (Eigen::Vector3d(0, 0, c_.gravity) + acc_kin_) - ext_force_;
    if (F.z() < 0) F.z() = 0;
    for (std::size_t k = 0; k < 2; ++k) {
      force_[k] = pin_[k].active ? Eigen::Vector3d(w[k] * F) : Eigen::Vector3d::Zero();
      if (stumble_[k]) {  // a face pushes back horizontally
        Eigen::Vector2d h = -foot_v_[k].head<2>();
        const double n = h.norm();
        h = n > 1e-9 ? Eigen::Vector2d(h / n) : Eigen::Vector2d(-1, 0);
        force_[k].head<2>() += h * mass_ * c_.gravity;
        force_[k].z() = std::min(force_[k].z(), 0.1 * mass_ * c_.gravity);
      }
    }
    // illegal: thighs, shanks, pelvis below the terrain; a trip
    Index illegal = trip_ ? 1 : 0;
    trip_ = false;
    auto below = [this](const Eigen::Vector3d& p_base, double r) {
      const Eigen::Vector3d x = base_p_ + base_R_ * p_base;
      return x.z() - r < terrain_height(x.x(), x.y());
    };
    auto near = [this](const Eigen::Vector3d& p_base, double r) {
      const Eigen::Vector3d x = base_p_ + base_R_ * p_base;
      return x.z() - r - c_.penalised_clearance < terrain_height(x.x(), x.y());
    };
    for (std::size_t k = 0; k < 2; ++k) {
      const LegFrames& L = legs_[k];
      const Eigen::Vector3d hip = L.joint_point[1];
      bool thigh = false, shank = false;
      for (double t : {0.5, 1.0}) thigh = thigh || below(hip + t * (L.knee - hip), c_.thigh_radius);
      for (double t : {0.3, 0.6}) shank = shank || below(L.knee + t * (L.ankle - L.knee), c_.shank_radius);
      illegal += (thigh ? 1 : 0) + (shank ? 1 : 0);
      penalised_[k] = near(L.knee, c_.shank_radius) ? mass_ * c_.gravity : 0.0;
      penalised_[2 + k] = near(hip, c_.thigh_radius) ? mass_ * c_.gravity : 0.0;
    }
    if (below(Eigen::Vector3d::Zero(), c_.pelvis_radius)) ++illegal;
    illegal_ = illegal;
  }

  HarnessConfig c_;
  double mass_ = 32.1;
  std::vector<std::string> names_;
  std::shared_ptr<const Heightfield> terrain_;
  struct FixedCommand {  // the last JointCommand, in fixed-size storage
    Eigen::Matrix<double, 12, 1> q = Eigen::Matrix<double, 12, 1>::Zero(), qd = Eigen::Matrix<double, 12, 1>::Zero(),
                                 kp = Eigen::Matrix<double, 12, 1>::Zero(), kd = Eigen::Matrix<double, 12, 1>::Zero(),
                                 tau_ff = Eigen::Matrix<double, 12, 1>::Zero();
  };
  FixedCommand cmd_;
  std::array<double, 12> q_{}, qd_{}, tau_{};
  std::array<LegFrames, 2> legs_{};
  std::array<Pin, 2> pin_{};
  int stance_ = 0;
  bool trip_ = false, fresh_ = true;
  double w1_ = 0.5;           ///< leg 1's weight in the double-support blend of the pelvis pose
  bool blend_fresh_ = true;   ///< the next blend starts at its target (after a reset)
  static constexpr double kLiftWeight = 0.02;  ///< a foot lifts off once its leg's weight is below this
  static constexpr double kComplianceDamping = 1e-6;  ///< (m^2) keeps the straight-knee leg's solve finite
  int kin_stance_ = -1;
  Eigen::Vector2d tip_ = Eigen::Vector2d::Zero(), tip_v_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d zmp_ = Eigen::Vector2d::Zero(), zmp_excess_ = Eigen::Vector2d::Zero();
  Eigen::Vector3d tip_pivot_ = Eigen::Vector3d::Zero(), kin_p_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d kin_R_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d base_p_ = Eigen::Vector3d::Zero(), prev_base_p_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d base_R_ = Eigen::Matrix3d::Identity(), prev_base_R_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d base_v_ = Eigen::Vector3d::Zero(), base_w_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d acc_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d prev_kin_v_ = Eigen::Vector3d::Zero(), acc_kin_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d ext_force_ = Eigen::Vector3d::Zero();
  std::array<Eigen::Vector3d, 2> foot_p_{}, foot_v_{}, force_{};
  std::array<Eigen::Matrix3d, 2> foot_R_{};
  std::array<std::array<Eigen::Vector3d, 4>, 2> sole_{}, prev_sole_{};
  std::array<bool, 2> stumble_{{false, false}};
  Index illegal_ = 0;
  std::array<double, 4> penalised_{};
  HarnessEvents events_;
};

static_assert(check_simulator_adapter<KinematicHarness>(), "KinematicHarness implements the adapter contract");

}  // namespace cmoe
