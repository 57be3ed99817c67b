// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The simulator adapter over MuJoCo (2.2.2, Debian's libmujoco-dev, and 3.x): the G1-like leg
/// model of sim/mujoco_model.hpp on a cmoe heightfield, with the PD law of the contract
/// (tau = kp (q* - q) + kd (qd* - qd) + tau_ff, clipped to each joint's effort) computed at
/// every MuJoCo step. Needs <mujoco/mujoco.h> and linking MuJoCo (CMake: `mujoco::mujoco`);
/// nothing else in cmoe includes it.
///
///   physics_dt      timestep x substeps (0.001 x 5 = the task's 5 ms by default)
///   base twist      the free joint's world linear velocity rotated into the base frame, and
///                   its angular velocity (MuJoCo keeps that one in the body frame)
///   imu             MuJoCo's gyro and accelerometer at the pelvis origin
///   feet            the ankle roll links: pose, velocity, the sum of the terrain's contact
///                   forces on their sole spheres (world frame), the sole points (the spheres'
///                   lowest points at the foot's pose)
///   illegal         pelvis, thighs and shanks touching the terrain (the harness's bodies)
///   penalised       |F| on the shanks (left, right), then the thighs, as the harness orders them
///   terrain_height  the heightfield read bilinearly (what the task's height maps sample; MuJoCo
///                   collides with its triangulation of the same cells)
///   divergence      a step that leaves MuJoCo's state non-finite, or that MuJoCo reports as
///                   unstable, is undone (the state before it is restored) and counted
///                   (`divergences()`); outputs stay finite
///
/// MuJoCo reports fatal errors through `mju_user_error`, whose default handler ends the
/// process; while none is installed, creating an adapter installs one that throws
/// std::runtime_error (caught by `create` and `step`, so a broken model or state gives an
/// error or a restored state, not an exit).

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/robot/robot_state.hpp"
#include "cmoe/sim/adapter.hpp"
#include "cmoe/sim/leg_kinematics.hpp"
#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/mujoco_model.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "cmoe/sim/vec_env.hpp"
#include "cmoe/terrain/heightfield.hpp"

#include <mujoco/mujoco.h>

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Core>
#include <Eigen/LU>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // clamp, copy
#include <array>      // array
#include <cmath>      // isfinite, abs
#include <cstring>    // memcpy
#include <map>        // map
#include <memory>     // unique_ptr, shared_ptr
#include <mutex>      // mutex, lock_guard
#include <stdexcept>  // runtime_error
#include <string>     // string
#include <type_traits>  // is_same
#include <vector>     // vector

namespace cmoe {

static_assert(std::is_same_v<mjtNum, double>, "cmoe's MuJoCo adapter needs MuJoCo built with double precision");

struct MujocoAdapterConfig {
  RobotDescription robot = g1_description();
  LegGeometry leg = LegGeometry::from(g1_description());
  MujocoModelConfig model;
  Index substeps = 5;              ///< MuJoCo steps per physics step (PD at every one)
  double contact_threshold = 2.0;  ///< a foot is in contact above this normal force (N; the authors' 2 N)
};

inline Status validate(const MujocoAdapterConfig& c) {
  if (Status s = validate(c.model); !s) return s.error();
  if (c.substeps < 1 || c.substeps > 1000)
    return make_error(ErrorCode::OutOfRange, "substeps", "in [1, 1000]", std::to_string(c.substeps), "MujocoAdapterConfig");
  if (!(c.contact_threshold >= 0 && std::isfinite(c.contact_threshold)))
    return make_error(ErrorCode::OutOfRange, "contact_threshold", ">= 0 N", std::to_string(c.contact_threshold),
                      "MujocoAdapterConfig");
  const double dt = c.model.timestep * static_cast<double>(c.substeps);
  if (!(dt <= 0.1))
    return make_error(ErrorCode::OutOfRange, "timestep x substeps", "<= 0.1 s", std::to_string(dt), "MujocoAdapterConfig");
  return {};
}

namespace detail {
[[noreturn]] inline void mujoco_throwing_error(const char* msg) { throw std::runtime_error(std::string("MuJoCo: ") + msg); }

struct MjModelDeleter {
  void operator()(mjModel* m) const noexcept { mj_deleteModel(m); }
};
struct MjDataDeleter {
  void operator()(mjData* d) const noexcept { mj_deleteData(d); }
};

// loads MJCF text from memory (2.2.2 has no mj_loadXMLString; its VFS holds fixed arrays)
inline Result<mjModel*> mujoco_load_xml(const std::string& xml) {
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* name = "cmoe_g1_legs.xml";
#if mjVERSION_HEADER >= 310
  if (mj_addBufferVFS(vfs.get(), name, xml.data(), static_cast<int>(xml.size())) != 0)
    return make_error(ErrorCode::InvalidArgument, "mujoco/vfs", "room for the model text", "full");
#else
  if (mj_makeEmptyFileVFS(vfs.get(), name, static_cast<int>(xml.size())) != 0)
    return make_error(ErrorCode::InvalidArgument, "mujoco/vfs", "room for the model text", "full");
  const int i = mj_findFileVFS(vfs.get(), name);
  std::memcpy(vfs->filedata[i], xml.data(), xml.size());
#endif
  char err[1000] = "";
  mjModel* m = nullptr;
  try {
    m = mj_loadXML(name, vfs.get(), err, sizeof err);
  } catch (const std::exception& e) {
    mj_deleteVFS(vfs.get());
    return make_error(ErrorCode::InvalidArgument, "mujoco/model", "a model MuJoCo loads", e.what());
  }
  mj_deleteVFS(vfs.get());
  if (!m) return make_error(ErrorCode::InvalidArgument, "mujoco/model", "a model MuJoCo loads", err);
  return m;
}
}  // namespace detail

/// The loaded model of one terrain, shared by any number of adapters (MuJoCo's model is
/// read-only while it steps; each adapter has its own mjData). A curriculum grid's heightfield
/// is tens of MiB: 512 environments share one copy.
class MujocoModel {
 public:
  /// Builds and loads the model on `terrain` (null: a plane at z = 0).
  static Result<std::shared_ptr<const MujocoModel>> create(std::shared_ptr<const Heightfield> terrain,
                                                           const MujocoAdapterConfig& c = {}) {
    if (Status s = validate(c); !s) return s.error();
    if (!mju_user_error) mju_user_error = &detail::mujoco_throwing_error;
    Result<std::string> xml = g1_legs_mjcf(c.robot, c.leg, c.model, terrain.get());
    if (!xml) return xml.error();
    Result<mjModel*> m = detail::mujoco_load_xml(xml.value());
    if (!m) return m.error();
    std::shared_ptr<MujocoModel> w(new MujocoModel());
    w->c_ = c;
    w->terrain_ = std::move(terrain);
    w->m_.reset(m.value());
    if (w->terrain_) {
      const MujocoHfield hf = mujoco_hfield(*w->terrain_, c.model.base_depth);
      const std::vector<float> data = mujoco_hfield_data(*w->terrain_, hf);
      if (w->m_->nhfield != 1 || static_cast<std::size_t>(w->m_->nhfielddata) != data.size())
        return make_error(ErrorCode::InvalidArgument, "mujoco/hfield", std::to_string(data.size()) + " cells",
                          std::to_string(w->m_->nhfielddata));
      std::copy(data.begin(), data.end(), w->m_->hfield_data);
    }
    if (Status s = w->find_ids(); !s) return s.error();
    return std::shared_ptr<const MujocoModel>(std::move(w));
  }

  const mjModel* get() const noexcept { return m_.get(); }
  const MujocoAdapterConfig& config() const noexcept { return c_; }
  const std::shared_ptr<const Heightfield>& terrain() const noexcept { return terrain_; }
  /// The robot's mass in the model (kg).
  double mass() const noexcept {
    double s = 0;
    for (int b = 1; b < m_->nbody; ++b) s += m_->body_mass[b];
    return s;
  }

  // indices into MuJoCo's arrays
  int qpos_base = 0, dof_base = 0, pelvis_body = 0, gyro_adr = 0, accel_adr = 0, terrain_geom = 0;
  std::array<int, 12> qpos_joint{}, dof_joint{}, actuator{};
  std::array<int, 2> foot_body{};
  /// per geom: 0 / 1 the left / right sole, 2 the pelvis (illegal), 3 + k penalised k and
  /// illegal (shank left, right, thigh left, right), -1 the rest
  std::vector<int> geom_role;

 private:
  MujocoModel() = default;

  Status find_ids() {
    const mjModel* m = m_.get();
    auto id = [&](mjtObj type, const std::string& name, int& out) -> Status {
      out = mj_name2id(m, type, name.c_str());
      if (out < 0) return make_error(ErrorCode::InvalidArgument, "mujoco/" + name, "in the model", "missing");
      return {};
    };
    int j = 0;
    if (Status s = id(mjOBJ_JOINT, "floating_base", j); !s) return s;
    qpos_base = m->jnt_qposadr[j];
    dof_base = m->jnt_dofadr[j];
    if (Status s = id(mjOBJ_BODY, "pelvis", pelvis_body); !s) return s;
    for (std::size_t i = 0; i < 12; ++i) {
      const std::string& n = c_.robot.joints[i].name;
      if (Status s = id(mjOBJ_JOINT, n, j); !s) return s;
      qpos_joint[i] = m->jnt_qposadr[j];
      dof_joint[i] = m->jnt_dofadr[j];
      if (Status s = id(mjOBJ_ACTUATOR, n, actuator[i]); !s) return s;
    }
    int gyro = 0, accel = 0;
    if (Status s = id(mjOBJ_SENSOR, "imu_gyro", gyro); !s) return s;
    if (Status s = id(mjOBJ_SENSOR, "imu_accel", accel); !s) return s;
    gyro_adr = m->sensor_adr[gyro];
    accel_adr = m->sensor_adr[accel];
    if (Status s = id(mjOBJ_GEOM, "terrain", terrain_geom); !s) return s;
    geom_role.assign(static_cast<std::size_t>(m->ngeom), -1);
    const char* sides[] = {"left", "right"};
    for (int k = 0; k < 2; ++k) {
      if (Status s = id(mjOBJ_BODY, std::string(sides[k]) + "_ankle_roll_link", foot_body[static_cast<std::size_t>(k)]); !s)
        return s;
      for (int p = 0; p < 4; ++p) {
        int g = 0;
        if (Status s = id(mjOBJ_GEOM, std::string(sides[k]) + "_sole_" + std::to_string(p), g); !s) return s;
        geom_role[static_cast<std::size_t>(g)] = k;
      }
      int g = 0;
      if (Status s = id(mjOBJ_GEOM, std::string(sides[k]) + "_shank", g); !s) return s;
      geom_role[static_cast<std::size_t>(g)] = 3 + k;
      if (Status s = id(mjOBJ_GEOM, std::string(sides[k]) + "_thigh", g); !s) return s;
      geom_role[static_cast<std::size_t>(g)] = 5 + k;
    }
    int g = 0;
    if (Status s = id(mjOBJ_GEOM, "pelvis", g); !s) return s;
    geom_role[static_cast<std::size_t>(g)] = 2;
    return {};
  }

  MujocoAdapterConfig c_;
  std::shared_ptr<const Heightfield> terrain_;
  std::unique_ptr<mjModel, detail::MjModelDeleter> m_;
};

class MujocoAdapter {
 public:
  /// An adapter on a shared model (see MujocoModel), reset at (0, 0).
  static Result<MujocoAdapter> create(std::shared_ptr<const MujocoModel> model) {
    if (!model) return make_error(ErrorCode::InvalidArgument, "model", "a MujocoModel", "null");
    MujocoAdapter a;
    a.w_ = std::move(model);
    a.m_ = a.w_->get();
    a.c_ = a.w_->config();
    a.terrain_ = a.w_->terrain();
    a.d_.reset(mj_makeData(a.m_));
    if (!a.d_) return make_error(ErrorCode::InvalidArgument, "mujoco/data", "mj_makeData", "failed");
    const std::size_t nq = static_cast<std::size_t>(a.m_->nq), nv = static_cast<std::size_t>(a.m_->nv);
    a.saved_qpos_.assign(nq, 0.0);
    a.saved_qvel_.assign(nv, 0.0);
    a.saved_act_.assign(static_cast<std::size_t>(a.m_->na), 0.0);
    a.saved_warm_.assign(nv, 0.0);
    a.scratch_M_.resize(a.m_->nv, a.m_->nv);
    a.scratch_J_.resize(6, a.m_->nv);
    a.scratch_S_.resize(a.m_->nv, 6);
    a.reset(ResetSpec{});
    return a;
  }
  /// An adapter with a model of its own on `terrain` (null: a plane at z = 0).
  static Result<MujocoAdapter> create(std::shared_ptr<const Heightfield> terrain, const MujocoAdapterConfig& c = {}) {
    Result<std::shared_ptr<const MujocoModel>> w = MujocoModel::create(std::move(terrain), c);
    if (!w) return w.error();
    return create(std::move(w).value());
  }

  MujocoAdapter(MujocoAdapter&&) noexcept = default;
  MujocoAdapter& operator=(MujocoAdapter&&) noexcept = default;

  // ---- the adapter contract (sim/adapter.hpp) ------------------------------------------------
  std::vector<std::string> joint_names() const { return c_.robot.joint_names(); }
  double physics_dt() const noexcept { return m_->opt.timestep * static_cast<double>(c_.substeps); }

  BasePose base_pose() const noexcept {
    BasePose p;
    const mjtNum* q = d_->qpos + w_->qpos_base;
    p.position = Eigen::Vector3d(q[0], q[1], q[2]);
    p.quat_wxyz = Eigen::Vector4d(q[3], q[4], q[5], q[6]);
    return p;
  }
  BaseTwist base_twist() const noexcept {
    BaseTwist t;
    const mjtNum* v = d_->qvel + w_->dof_base;
    t.linear = rotation_wxyz(base_pose().quat_wxyz).transpose() * Eigen::Vector3d(v[0], v[1], v[2]);
    t.angular = Eigen::Vector3d(v[3], v[4], v[5]);
    return t;
  }
  ImuSample imu() const noexcept {
    ImuSample s;
    const mjtNum* g = d_->sensordata + w_->gyro_adr;
    const mjtNum* a = d_->sensordata + w_->accel_adr;
    s.angular_velocity = Eigen::Vector3d(g[0], g[1], g[2]);
    s.linear_acceleration = Eigen::Vector3d(a[0], a[1], a[2]);
    s.quat_wxyz = base_pose().quat_wxyz;
    return s;
  }
  void joint_positions(VectorRef<double> out) const noexcept {
    for (Index i = 0; i < std::min<Index>(12, out.size()); ++i) out(i) = d_->qpos[w_->qpos_joint[static_cast<std::size_t>(i)]];
  }
  void joint_velocities(VectorRef<double> out) const noexcept {
    for (Index i = 0; i < std::min<Index>(12, out.size()); ++i) out(i) = d_->qvel[w_->dof_joint[static_cast<std::size_t>(i)]];
  }
  void joint_torques(VectorRef<double> out) const noexcept {
    for (Index i = 0; i < std::min<Index>(12, out.size()); ++i) out(i) = tau_[static_cast<std::size_t>(i)];
  }
  Index n_feet() const noexcept { return 2; }
  FootContact foot(Index i) const noexcept {
    FootContact f;
    const std::size_t k = static_cast<std::size_t>(std::clamp<Index>(i, 0, 1));
    const int b = w_->foot_body[k];
    f.position = Eigen::Vector3d(d_->xpos[3 * b], d_->xpos[3 * b + 1], d_->xpos[3 * b + 2]);
    f.quat_wxyz = Eigen::Vector4d(d_->xquat[4 * b], d_->xquat[4 * b + 1], d_->xquat[4 * b + 2], d_->xquat[4 * b + 3]);
    mjtNum v6[6];
    mj_objectVelocity(m_, d_.get(), mjOBJ_BODY, b, v6, 0);  // world frame: (angular, linear)
    f.velocity = Eigen::Vector3d(v6[3], v6[4], v6[5]);
    f.contact_force = foot_force_[k];
    const Eigen::Matrix3d R = rotation_wxyz(f.quat_wxyz);
    for (std::size_t s = 0; s < 4; ++s) f.sole_points[s] = f.position + R * c_.leg.sole_points[s];
    f.contact = foot_force_[k].z() > c_.contact_threshold;
    return f;
  }
  Index illegal_contacts() const noexcept { return illegal_; }
  void penalised_contacts(std::vector<double>& out) const { out.assign(penalised_.begin(), penalised_.end()); }
  double terrain_height(double x, double y) const noexcept {
    return terrain_ ? static_cast<double>(height_bilinear(*terrain_, x, y)) : 0.0;
  }
  const Heightfield* terrain() const noexcept { return terrain_.get(); }

  /// Holds `c` until the next call; a command of the wrong size or with a non-finite value is
  /// ignored (the last valid one stays).
  void set_joint_command(const JointCommand& c) noexcept {
    if (c.q.size() != 12 || c.qd.size() != 12 || c.kp.size() != 12 || c.kd.size() != 12 || c.tau_ff.size() != 12) return;
    if (!c.q.allFinite() || !c.qd.allFinite() || !c.kp.allFinite() || !c.kd.allFinite() || !c.tau_ff.allFinite()) return;
    for (Index i = 0; i < 12; ++i) {
      const std::size_t k = static_cast<std::size_t>(i);
      cmd_q_[k] = c.q(i), cmd_qd_[k] = c.qd(i), cmd_kp_[k] = c.kp(i), cmd_kd_[k] = c.kd(i), cmd_tau_[k] = c.tau_ff(i);
    }
  }
  /// A world force on the pelvis for the next physics step (non-finite: ignored).
  void apply_base_force(const Eigen::Vector3d& f) noexcept {
    if (f.allFinite()) ext_force_ = f;
  }

  /// One physics step: `substeps` MuJoCo steps, the PD law at each.
  void step() {
    save_state();
    bool ok = true;
    try {
      for (Index s = 0; s < c_.substeps && ok; ++s) {
        for (std::size_t i = 0; i < 12; ++i) {
          const JointSpec& j = c_.robot.joints[i];
          const double q = d_->qpos[w_->qpos_joint[i]], qd = d_->qvel[w_->dof_joint[i]];
          const double t = cmd_kp_[i] * (cmd_q_[i] - q) + cmd_kd_[i] * (cmd_qd_[i] - qd) + cmd_tau_[i];
          tau_[i] = std::clamp(t, -j.effort_limit, j.effort_limit);
          d_->ctrl[w_->actuator[i]] = tau_[i];
        }
        for (int k = 0; k < 3; ++k) d_->xfrc_applied[6 * w_->pelvis_body + k] = ext_force_(k);
        d_->xfrc_applied[6 * w_->pelvis_body + 2] += payload_ * m_->opt.gravity[2];  // its weight
        const int bad_before = d_->warning[mjWARN_BADQACC].number;
        mj_step(m_, d_.get());
        ok = d_->warning[mjWARN_BADQACC].number == bad_before && state_finite();
      }
    } catch (const std::exception&) {
      ok = false;
    }
    if (!ok) {
      ++divergences_;
      restore_state();
    }
    for (int k = 0; k < 3; ++k) d_->xfrc_applied[6 * w_->pelvis_body + k] = 0;
    ext_force_.setZero();
    update_contacts();
  }

  /// A new episode: the joints at `r.q` (or the default pose; clamped to the limits), the base
  /// at (x, y) with yaw, level, as low as puts the lowest sole point on the terrain.
  void reset(const ResetSpec& r) {
    mj_resetData(m_, d_.get());
    for (Index i = 0; i < 12; ++i) {
      const std::size_t k = static_cast<std::size_t>(i);
      const JointSpec& j = c_.robot.joints[k];
      const double q = r.q.size() == 12 && std::isfinite(r.q(i)) ? std::clamp(r.q(i), j.lower, j.upper) : j.default_position;
      d_->qpos[w_->qpos_joint[k]] = q;
      d_->qvel[w_->dof_joint[k]] = r.qd.size() == 12 && std::isfinite(r.qd(i)) ? r.qd(i) : 0.0;
      cmd_q_[k] = q, cmd_qd_[k] = 0, cmd_kp_[k] = j.kp, cmd_kd_[k] = j.kd, cmd_tau_[k] = 0;
      tau_[k] = 0;
    }
    const double x = std::isfinite(r.x) ? r.x : 0.0, y = std::isfinite(r.y) ? r.y : 0.0;
    const double yaw = std::isfinite(r.yaw) ? r.yaw : 0.0;
    mjtNum* b = d_->qpos + w_->qpos_base;
    b[0] = x, b[1] = y, b[2] = 0;
    b[3] = std::cos(0.5 * yaw), b[4] = 0, b[5] = 0, b[6] = std::sin(0.5 * yaw);
    mj_kinematics(m_, d_.get());
    // lift the base so that the lowest sole point rests on the terrain under it
    double lift = -1e300;
    for (std::size_t k = 0; k < 2; ++k) {
      const int fb = w_->foot_body[k];
      const Eigen::Vector3d p(d_->xpos[3 * fb], d_->xpos[3 * fb + 1], d_->xpos[3 * fb + 2]);
      Eigen::Matrix3d R;
      for (int a = 0; a < 3; ++a)
        for (int e = 0; e < 3; ++e) R(a, e) = d_->xmat[9 * fb + 3 * a + e];
      for (const Eigen::Vector3d& s : c_.leg.sole_points) {
        const Eigen::Vector3d w = p + R * s;
        lift = std::max(lift, terrain_height(w.x(), w.y()) - w.z());
      }
    }
    b[2] = lift;
    const Eigen::Vector3d v = r.base_linear_velocity.allFinite() ? r.base_linear_velocity : Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) d_->qvel[w_->dof_base + k] = v(k);
    ext_force_.setZero();
    mj_forward(m_, d_.get());
    update_contacts();
  }

  /// A payload on the pelvis (kg, clamped to [-5, 50]; the task's mass randomisation), carried
  /// as its weight: a vertical force at the pelvis (the model, shared, keeps its masses and
  /// inertias).
  void set_payload(double kg) noexcept { payload_ = std::isfinite(kg) ? std::clamp(kg, -5.0, 50.0) : 0.0; }

  // ---- a gait model (sim/scripted_gait.hpp, is_gait_model_v) --------------------------------
  const LegGeometry& leg_geometry() const noexcept { return c_.leg; }
  const RobotDescription& robot() const noexcept { return c_.robot; }
  /// MuJoCo holds no feet: the gait keeps a grounded foot where it is.
  bool foot_pin(int, Eigen::Vector3d&, Eigen::Matrix3d&) const noexcept { return false; }
  /// Per leg, the joint-space inertia and load at the last MuJoCo step's state: M's block of
  /// the leg's joints, and MuJoCo's bias forces (gravity, Coriolis) on them blended, by the
  /// share s of the weight the leg carries, towards the load that holds the whole robot up on
  /// that leg with its foot held (S^T bias, the pelvis's velocity following from the leg's joint
  /// rates: v = S q'). Shares: the feet's measured normal forces over both's.
  /// (The inertia stays the leg's own: S^T M S, the body's inertia seen through a held foot,
  /// gives a computed-torque controller gains that MuJoCo's soft contacts, under a command held
  /// for 5 ms, do not hold: the feet chatter and the robot falls in its first double support.)
  void joint_space_model(std::array<Eigen::Matrix<double, 6, 6>, 2>& H, std::array<double, 12>& load) const {
    const double fl = std::max(0.0, foot_force_[0].z()), fr = std::max(0.0, foot_force_[1].z());
    const double total = fl + fr;
    std::array<double, 2> shares{};
    if (total > c_.contact_threshold) shares = {{fl / total, fr / total}};
    joint_space_model(H, load, shares);
  }
  /// The same with the legs' shares of the weight given (a controller that knows which feet
  /// it stands on: the gait's plan).
  void joint_space_model(std::array<Eigen::Matrix<double, 6, 6>, 2>& H, std::array<double, 12>& load,
                         const std::array<double, 2>& shares) const {
    const int nv = m_->nv;
    Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& M = scratch_M_;
    mj_fullM(m_, M.data(), d_->qM);
    const Eigen::Map<const Eigen::Matrix<mjtNum, Eigen::Dynamic, 1>> bias(d_->qfrc_bias, nv);
    for (std::size_t k = 0; k < 2; ++k) {
      const int* dof = &w_->dof_joint[6 * k];
      Eigen::Matrix<double, 6, 6>& h = H[k];
      for (int i = 0; i < 6; ++i) {
        load[6 * k + static_cast<std::size_t>(i)] = bias(dof[i]);
        for (int j = 0; j < 6; ++j) h(i, j) = M(dof[i], dof[j]);
      }
      double share = std::isfinite(shares[k]) ? std::clamp(shares[k], 0.0, 1.0) : 0.0;
      if (share <= 0) continue;
      // the foot's 6-D Jacobian; held, A v_base + B q'_leg = 0
      Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& J = scratch_J_;
      mj_jacBody(m_, d_.get(), J.data(), J.data() + 3 * nv, w_->foot_body[k]);
      Eigen::Matrix<double, 6, 6> A, B;
      for (int r = 0; r < 6; ++r)
        for (int j = 0; j < 6; ++j) {
          A(r, j) = J(r, w_->dof_base + j);
          B(r, j) = J(r, dof[j]);
        }
      Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(A);
      if (!lu.isInvertible()) continue;
      Eigen::Matrix<double, Eigen::Dynamic, 6>& S = scratch_S_;
      S.setZero();
      S.middleRows(w_->dof_base, 6) = -lu.solve(B);
      for (int j = 0; j < 6; ++j) S(dof[j], j) = 1.0;
      const Eigen::Matrix<double, 6, 1> le = S.transpose() * bias;
      for (int i = 0; i < 6; ++i) {
        double& l = load[6 * k + static_cast<std::size_t>(i)];
        l += share * (le(i) - l);
      }
    }
  }

  // ---- beyond the contract -----------------------------------------------------------------
  /// Steps undone because MuJoCo's state diverged.
  Index divergences() const noexcept { return divergences_; }
  const mjModel* model() const noexcept { return m_; }
  const mjData* data() const noexcept { return d_.get(); }
  const MujocoAdapterConfig& config() const noexcept { return c_; }
  /// The robot's mass with the payload (kg).
  double mass() const noexcept { return w_->mass() + payload_; }
  const MujocoModel& shared_model() const noexcept { return *w_; }

 private:
  MujocoAdapter() = default;

  bool state_finite() const noexcept {
    for (int i = 0; i < m_->nq; ++i)
      if (!std::isfinite(d_->qpos[i])) return false;
    for (int i = 0; i < m_->nv; ++i)
      if (!std::isfinite(d_->qvel[i]) || !std::isfinite(d_->qacc[i])) return false;
    return true;
  }
  void save_state() {
    std::copy(d_->qpos, d_->qpos + m_->nq, saved_qpos_.begin());
    std::copy(d_->qvel, d_->qvel + m_->nv, saved_qvel_.begin());
    std::copy(d_->act, d_->act + m_->na, saved_act_.begin());
    std::copy(d_->qacc_warmstart, d_->qacc_warmstart + m_->nv, saved_warm_.begin());
    saved_time_ = d_->time;
  }
  void restore_state() {
    std::copy(saved_qpos_.begin(), saved_qpos_.end(), d_->qpos);
    std::copy(saved_qvel_.begin(), saved_qvel_.end(), d_->qvel);
    std::copy(saved_act_.begin(), saved_act_.end(), d_->act);
    std::copy(saved_warm_.begin(), saved_warm_.end(), d_->qacc_warmstart);
    d_->time = saved_time_;
    for (int i = 0; i < m_->nu; ++i) d_->ctrl[i] = 0;
    try {
      mj_forward(m_, d_.get());
    } catch (const std::exception&) {
    }
  }

  // the terrain's forces on the feet, illegal and penalised contacts, from MuJoCo's contacts
  void update_contacts() {
    foot_force_[0].setZero();
    foot_force_[1].setZero();
    penalised_.fill(0.0);
    std::array<bool, 7> touching{};
    for (int i = 0; i < d_->ncon; ++i) {
      const mjContact& con = d_->contact[i];
      int robot = -1;
      double sign = 1;  // MuJoCo's contact force acts on geom2, along the normal from geom1
      if (con.geom1 == w_->terrain_geom) robot = con.geom2;
      else if (con.geom2 == w_->terrain_geom) robot = con.geom1, sign = -1;
      if (robot < 0) continue;
      const int role = w_->geom_role[static_cast<std::size_t>(robot)];
      if (role < 0) continue;
      mjtNum f6[6];
      mj_contactForce(m_, d_.get(), i, f6);
      Eigen::Vector3d F = Eigen::Vector3d::Zero();  // world: frame rows are the normal and tangents
      for (int a = 0; a < 3; ++a)
        for (int e = 0; e < 3; ++e) F(e) += con.frame[3 * a + e] * f6[a];
      F *= sign;
      touching[static_cast<std::size_t>(role)] = true;
      if (role < 2) foot_force_[static_cast<std::size_t>(role)] += F;
      else if (role >= 3) penalised_[static_cast<std::size_t>(role - 3)] += F.norm();
    }
    illegal_ = 0;
    for (std::size_t r = 2; r < 7; ++r) illegal_ += touching[r] ? 1 : 0;
  }

  std::shared_ptr<const MujocoModel> w_;
  const mjModel* m_ = nullptr;  // w_'s
  MujocoAdapterConfig c_;
  std::shared_ptr<const Heightfield> terrain_;
  std::unique_ptr<mjData, detail::MjDataDeleter> d_;
  double payload_ = 0;
  std::array<double, 12> cmd_q_{}, cmd_qd_{}, cmd_kp_{}, cmd_kd_{}, cmd_tau_{}, tau_{};
  Eigen::Vector3d ext_force_ = Eigen::Vector3d::Zero();
  std::array<Eigen::Vector3d, 2> foot_force_{};
  std::array<double, 4> penalised_{};
  Index illegal_ = 0, divergences_ = 0;
  std::vector<double> saved_qpos_, saved_qvel_, saved_act_, saved_warm_;
  // joint_space_model's work space (sized once: no allocation per call)
  mutable Eigen::Matrix<mjtNum, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> scratch_M_, scratch_J_;
  mutable Eigen::Matrix<double, Eigen::Dynamic, 6> scratch_S_;
  double saved_time_ = 0;
};

/// The vectorised locomotion environment on MuJoCo: every environment an adapter on one
/// shared model of the environment's curriculum grid. Errors name a bad config.
template <class S>
Result<std::unique_ptr<SimVecEnv<S, MujocoAdapter>>> make_mujoco_vec_env(const SimVecEnvConfig& c,
                                                                         const MujocoAdapterConfig& m = {}) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(m); !s) return s.error();
  if (c.expert)  // (the expert's look-ahead runs on copies of the simulator)
    return make_error(ErrorCode::InvalidArgument, "expert", "false on MuJoCo", "true",
                      "the gait expert needs a copyable simulator: the kinematic harness");
  // the model on a small field first: whatever MuJoCo refuses is refused here, as an error
  if (Result<std::shared_ptr<const MujocoModel>> probe = MujocoModel::create(
          std::make_shared<const Heightfield>(make_heightfield(8, 8, c.tile.horizontal_scale)), m);
      !probe)
    return probe.error();
  std::shared_ptr<const MujocoModel> shared;
  auto factory = [&shared, m](std::shared_ptr<const Heightfield> terrain) {
    if (!shared || shared->terrain() != terrain) {
      Result<std::shared_ptr<const MujocoModel>> w = MujocoModel::create(std::move(terrain), m);
      CMOE_ASSERT(w, "make_mujoco_vec_env: the grid's model");
      shared = std::move(w).value();
    }
    Result<MujocoAdapter> a = MujocoAdapter::create(shared);
    CMOE_ASSERT(a, "make_mujoco_vec_env: an adapter");
    return std::move(a).value();
  };
  return std::unique_ptr<SimVecEnv<S, MujocoAdapter>>(new SimVecEnv<S, MujocoAdapter>(c, m.robot, factory));
}

namespace detail {
// an adapter per robot, each runway's model loaded once (the first robot on it) and shared
inline AdapterMaker<MujocoAdapter> mujoco_maker(const MujocoAdapterConfig& m) {
  struct Cache {
    std::mutex lock;
    std::map<const Heightfield*, std::shared_ptr<const MujocoModel>> models;
  };
  auto cache = std::make_shared<Cache>();
  return [cache, m](const std::shared_ptr<const Heightfield>& runway) {
    std::shared_ptr<const MujocoModel> w;
    {
      const std::lock_guard<std::mutex> g(cache->lock);
      std::shared_ptr<const MujocoModel>& slot = cache->models[runway.get()];
      if (!slot) {
        Result<std::shared_ptr<const MujocoModel>> r = MujocoModel::create(runway, m);
        CMOE_ASSERT(r, "run_benchmark_mujoco: a runway's model");
        slot = std::move(r).value();
      }
      w = slot;
    }
    Result<MujocoAdapter> a = MujocoAdapter::create(std::move(w));
    CMOE_ASSERT(a, "run_benchmark_mujoco: an adapter");
    return std::move(a).value();
  };
}
}  // namespace detail

/// The paper's benchmark in MuJoCo: the harness benchmark's runways, spawn points and random
/// streams (so that episodes compare robot by robot, `compare_benchmarks`), each runway's model
/// loaded once and shared by the robots on it.
inline Result<BenchmarkReport> run_benchmark_mujoco(const BenchmarkConfig& c,
                                                    const std::function<BatchController(Index)>& controller_for,
                                                    const MujocoAdapterConfig& m = {}) {
  if (Status s = validate(m); !s) return s.error();
  return run_benchmark_on<MujocoAdapter>(c, controller_for, detail::mujoco_maker(m), m.robot);
}

/// The same with the scripted gait as the controller (the harness's run_benchmark_scripted).
inline Result<BenchmarkReport> run_benchmark_mujoco_scripted(const BenchmarkConfig& c, const ScriptedGaitConfig& gait,
                                                             const MujocoAdapterConfig& m = {},
                                                             GaitKind kind = GaitKind::Scripted) {
  if (Status s = validate(m); !s) return s.error();
  return run_benchmark_scripted_on<MujocoAdapter>(c, gait, detail::mujoco_maker(m), m.robot, kind);
}

}  // namespace cmoe
