# SPDX-License-Identifier: BSD-3-Clause
"""The PolicySpec of a cmoe policy file ("cmoe_policy", include/cmoe/io/deploy_formats.hpp) for a
policy trained with the authors' G1 settings (unitree_rl_gym's g1_12dof and the CMoE G1 config):
the 12 leg joints in URDF order with limits, defaults and PD gains, action scale 0.25 and clip
100, 0.005 s x 4, the observation config, the height grid (x outer, absolute terrain z, the
authors' mean-of-neighbours read-out) and the observation clip 100.
"""

import torch

JOINTS = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
LOWER = (-2.531, -0.524, -2.758, -0.087, -0.873, -0.262)
UPPER = (2.880, 2.967, 2.758, 2.880, 0.524, 0.262)
VELOCITY = (32, 20, 32, 20, 37, 37)
EFFORT = (88, 139, 88, 139, 50, 50)
DEFAULT = (-0.1, 0.0, 0.0, 0.3, -0.2, 0.0)
KP = (100, 100, 100, 150, 40, 40)
KD = (2, 2, 2, 4, 2, 2)


def g1_joints():
    out = []
    for side in ("left", "right"):
        for k, name in enumerate(JOINTS):
            lo, hi = LOWER[k], UPPER[k]
            if side == "right" and name == "hip_roll":  # mirrored
                lo, hi = -UPPER[k], -LOWER[k]
            out.append({"name": "%s_%s_joint" % (side, name), "lower": lo, "upper": hi,
                        "velocity_limit": VELOCITY[k], "effort_limit": EFFORT[k],
                        "default_position": DEFAULT[k], "kp": KP[k], "kd": KD[k]})
    return out


def g1_spec(observation):
    """The spec dict for a network with this observation config (12 actions)."""
    if observation["n_actions"] != 12:
        raise ValueError("the G1 spec has 12 joints, the network %d actions" % observation["n_actions"])
    return {
        "robot": {"name": "unitree_g1_12dof", "action_scale": 0.25, "action_clip": 100.0,
                  "sim_dt": 0.005, "decimation": 4, "joints": g1_joints()},
        "observation": dict(observation),
        "map": {"rows": observation["height_rows"], "cols": observation["height_cols"],
                "x_min": -0.1, "y_min": -0.3, "dx": 0.1, "dy": 0.1, "order": "x_outer",
                "frame": "absolute", "yaw": "noise_only", "readout": "mean4",
                "base_offset": 0.5, "relative_clip": 1.0},
        "observation_clip": 100.0,
    }


def test_vector(model, n_obs, seed=0, tolerance=1e-5):
    """An actor observation (standard normal, seeded) and the twin's action mean for it."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(1, n_obs, generator=g, dtype=torch.float32)
    with torch.no_grad():
        mean, _ = model.act_mean(obs)
    return {"observation": [float(v) for v in obs[0].tolist()],
            "action": [float(v) for v in mean[0].tolist()], "tolerance": tolerance}
