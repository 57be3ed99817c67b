#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Exports an rsl_rl checkpoint of the authors' CMoE code (model_N.pt, holding
"model_state_dict") to a cmoe model file that the C++ library loads.

    /usr/bin/python3 tools/export_checkpoint.py model_5000.pt policy.cmoe
    /usr/bin/python3 tools/export_checkpoint.py model_5000.pt policy.json --variant vanilla_moe
    /usr/bin/python3 tools/export_checkpoint.py model_5000.pt g1.cmoe --policy

With --policy the file is a deployable policy (kind "cmoe_policy"): the network, the PolicySpec
of the authors' G1 setup (tools/python/cmoe_spec.py: joints, limits, defaults, gains, action
scale, timing, observation, height grid) and a test vector, an observation and the action this
exporter's PyTorch twin computes for it, which the C++ loader reproduces before it accepts the
file.

The variant (cmoe, vanilla_moe, base) and every size are read from the state_dict's shapes; the
height grid (rows x cols, x outer) cannot be, and defaults to the authors' 11 x 7 (--height-grid).
The checkpoint is then compared key by key and shape by shape with the network those sizes
describe (tools/python/cmoe_twin.py); any missing key, unexpected key or wrong shape is reported
by name and nothing is written. Output: MessagePack unless the name ends in .json.
Exit status: 0 written, 1 refused, 2 usage.
"""
import argparse
import os
import re
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "python"))

import torch  # noqa: E402

import cmoe_file  # noqa: E402
import cmoe_spec  # noqa: E402
import cmoe_twin  # noqa: E402


class ExportError(Exception):
    pass


def chain(sd, prefix):
    """Sizes of the Linear layers prefix.{0,2,4,...}: [n_in, out_0, out_1, ...]."""
    dims, k = [], 0
    while prefix + "%d.weight" % k in sd:
        w = sd[prefix + "%d.weight" % k]
        if w.dim() != 2:
            raise ExportError("%s%d.weight has shape %s, expected a matrix" % (prefix, k, list(w.shape)))
        if not dims:
            dims.append(int(w.shape[1]))
        dims.append(int(w.shape[0]))
        k += 2
    if not dims:
        raise ExportError("no layers under %s (looked for %s0.weight)" % (prefix, prefix))
    return dims


def detect_variant(sd):
    if "actor.0.weight" in sd:
        return "base"
    if "experts.0.actor.0.weight" not in sd:
        raise ExportError("neither experts.0.actor.0.weight (CMoE / Vanilla MoE) nor actor.0.weight (Base) found")
    if "terrain_estimator.encoder.0.weight" in sd:
        return "cmoe"
    return "vanilla_moe"


def infer_config(sd, variant, height_grid):
    c = cmoe_twin.official_config(variant)
    if "std" not in sd:
        raise ExportError("missing key std")
    n_act = int(sd["std"].shape[0])
    c["observation"]["n_actions"] = n_act
    frame = 9 + 3 * n_act

    enc = chain(sd, "state_estimator.encoder.")
    dec = chain(sd, "state_estimator.decoder.")
    for k in ("state_estimator.fc_mu.weight", "state_estimator.fc_explicit.weight"):
        if k not in sd:
            raise ExportError("missing key " + k)
    se = {"n_input": enc[0], "encoder_hidden": enc[1:],
          "n_latent": int(sd["state_estimator.fc_mu.weight"].shape[0]),
          "n_velocity": int(sd["state_estimator.fc_explicit.weight"].shape[0]),
          "decoder_hidden": dec[1:-1], "n_target": dec[-1]}
    c["state_estimator"] = se
    if se["n_input"] % frame != 0:
        raise ExportError("state_estimator input %d is not a whole number of %d-d frames (n_actions %d)"
                          % (se["n_input"], frame, n_act))
    c["observation"]["history"] = se["n_input"] // frame

    if variant == "base":
        actor, critic = chain(sd, "actor."), chain(sd, "critic.")
        c["n_experts"] = 1
    else:
        n = 0
        while "experts.%d.actor.0.weight" % n in sd:
            n += 1
        c["n_experts"] = n
        actor, critic = chain(sd, "experts.0.actor."), chain(sd, "experts.0.critic.")
        gate = chain(sd, "gating_network.")
        c["gate_hidden"] = gate[1:-1]
    c["actor_hidden"], c["critic_hidden"] = actor[1:-1], critic[1:-1]

    if variant != "vanilla_moe":
        tenc = chain(sd, "terrain_estimator.encoder.")
        tdec = chain(sd, "terrain_estimator.decoder.")
        if "terrain_estimator.fc_mu.weight" not in sd:
            raise ExportError("missing key terrain_estimator.fc_mu.weight")
        c["terrain_estimator"] = {"n_input": tenc[0], "encoder_hidden": tenc[1:],
                                  "n_latent": int(sd["terrain_estimator.fc_mu.weight"].shape[0]),
                                  "decoder_hidden": tdec[1:-1]}
        n_heights = tenc[0]
    else:
        n_heights = actor[0] - frame - se["n_velocity"] - se["n_latent"]
    if height_grid is None:
        height_grid = (11, 7) if n_heights == 77 else None
    if height_grid is None or height_grid[0] * height_grid[1] != n_heights:
        raise ExportError("%d heights: give --height-grid ROWSxCOLS with ROWS*COLS = %d" % (n_heights, n_heights))
    c["observation"]["height_rows"], c["observation"]["height_cols"] = height_grid

    n_critic = critic[0]
    if n_critic == frame + 3 + 3 + n_heights:
        c["observation"]["critic_disturbance"] = True
    elif n_critic == frame + 3 + n_heights:
        c["observation"]["critic_disturbance"] = False
    else:
        raise ExportError("critic input %d is neither frame+velocity+force+heights (%d) nor frame+velocity+heights (%d)"
                          % (n_critic, frame + 6 + n_heights, frame + 3 + n_heights))

    if variant == "cmoe":
        gp, tp = chain(sd, "gate_projector."), chain(sd, "terrain_projector.")
        if "prototypes.weight" not in sd:
            raise ExportError("missing key prototypes.weight")
        c["contrastive"] = {"gate_projector_hidden": gp[1:-1], "terrain_projector_hidden": tp[1:-1],
                            "n_embedding": gp[-1], "n_prototypes": int(sd["prototypes.weight"].shape[0])}
    return c


def compare(sd, model):
    """Lists every disagreement between a checkpoint and the network a config builds."""
    want = model.state_dict()
    problems = []
    for k in want:
        if k not in sd:
            problems.append("missing key %s (shape %s)" % (k, list(want[k].shape)))
        elif list(sd[k].shape) != list(want[k].shape):
            problems.append("key %s has shape %s, expected %s" % (k, list(sd[k].shape), list(want[k].shape)))
    for k in sd:
        if k not in want:
            problems.append("unexpected key %s (shape %s)" % (k, list(sd[k].shape)))
    for k in want:
        if k in sd and sd[k].is_floating_point() and not torch.isfinite(sd[k]).all():
            problems.append("key %s holds NaN or Inf" % k)
    return problems


def load_state_dict(path):
    obj = torch.load(path, map_location="cpu")
    if isinstance(obj, dict) and "model_state_dict" in obj:
        return obj["model_state_dict"], obj.get("iter")
    if isinstance(obj, dict) and all(isinstance(v, torch.Tensor) for v in obj.values()):
        return obj, None
    raise ExportError("%s holds neither a model_state_dict nor a state_dict" % path)


def export(checkpoint, out, variant="auto", height_grid=None, policy=False):
    sd, iteration = load_state_dict(checkpoint)
    if variant == "auto":
        variant = detect_variant(sd)
    config = infer_config(sd, variant, height_grid)
    model = cmoe_twin.ActorCritic(config)
    problems = compare(sd, model)
    if problems:
        raise ExportError("the checkpoint does not match a %s network:\n  " % variant + "\n  ".join(problems))
    model.load_state_dict(sd)
    config["layout"] = cmoe_twin.layout(config)
    metadata = {"source": os.path.basename(checkpoint), "exported_by": "tools/export_checkpoint.py"}
    if iteration is not None:
        metadata["iteration"] = int(iteration)
    if policy:
        n_obs = config["layout"]["actor"][-1]["offset"] + config["layout"]["actor"][-1]["size"]
        doc = {"actor_critic": config, "spec": cmoe_spec.g1_spec(config["observation"]),
               "test_vector": cmoe_spec.test_vector(model, n_obs)}
        cmoe_file.write_model(out, "cmoe_policy", doc, model.state_dict(), metadata)
    else:
        cmoe_file.write_model(out, "cmoe_actor_critic", config, model.state_dict(), metadata)
    # read it back: every tensor must be what the checkpoint held
    _, _, _, back = cmoe_file.read_model(out)
    for k, v in model.state_dict().items():
        if not torch.equal(back[k], v.to(torch.float32)):
            raise ExportError("tensor %s did not survive the round trip" % k)
    return config


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoint")
    p.add_argument("output")
    p.add_argument("--variant", default="auto", choices=["auto", "cmoe", "vanilla_moe", "base"])
    p.add_argument("--height-grid", default=None, help="ROWSxCOLS of the height scan (x outer), e.g. 11x7")
    p.add_argument("--policy", action="store_true",
                   help="write a deployable policy file: network, the G1 PolicySpec and a test vector")
    a = p.parse_args(argv)
    grid = None
    if a.height_grid:
        m = re.fullmatch(r"(\d+)x(\d+)", a.height_grid)
        if not m:
            p.error("--height-grid takes ROWSxCOLS, e.g. 11x7")
        grid = (int(m.group(1)), int(m.group(2)))
    try:
        c = export(a.checkpoint, a.output, a.variant, grid, a.policy)
    except ExportError as e:
        print("refused: %s" % e, file=sys.stderr)
        return 1
    print("wrote %s: %s, %d experts, %d actions" % (a.output, c["variant"], c["n_experts"], c["observation"]["n_actions"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
