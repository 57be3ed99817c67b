#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Generates the network fixtures from the PyTorch twin (tools/python/cmoe_twin.py):

    /usr/bin/python3 tools/golden/make_network_golden.py [output-directory]

writes network.json, exported_small_cmoe.json and exported_small_policy.json (default:
tests/golden/).

network.json
  small.<variant>:    a reduced network of each variant (cmoe, vanilla_moe, base) with hashed
                      weights (tools/python/hashed.py): inputs, the action mean, gate weights,
                      value and estimator outputs; autograd gradients of
                      J = sum(d_mean * mean) + sum(d_value * value) for every parameter; L_CS
                      with its terms and gradients (given noise), L_AE and its gradients.
  official.<variant>: the authors' sizes with hashed weights: inputs and forward outputs.
  exported:           inputs and twin outputs for exported_small_cmoe.json, a cmoe file written
                      by tools/export_checkpoint.py from a torch.save'd checkpoint of a small CMoE
                      with PyTorch's default initialisation; exported_small_policy.json is
                      the same checkpoint as a policy file (--policy: the G1 spec and a test
                      vector of the twin's action).
"""
import copy
import json
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "python"))
sys.path.insert(0, os.path.join(HERE, ".."))

import torch  # noqa: E402

import cmoe_twin  # noqa: E402
import export_checkpoint  # noqa: E402
import hashed  # noqa: E402

torch.manual_seed(20261213)
DT = torch.float32


def t(x):
    x = x.detach().to(torch.float64).contiguous()
    return {"shape": list(x.shape), "data": [float(v) for v in x.flatten().tolist()]}


def small_config(variant):
    c = cmoe_twin.official_config(variant)
    c["observation"].update({"n_actions": 2, "history": 3, "height_rows": 3, "height_cols": 2})
    c["state_estimator"] = {"n_input": 45, "encoder_hidden": [10, 8], "n_latent": 4, "n_velocity": 3,
                            "decoder_hidden": [6], "n_target": 15}
    if variant != "vanilla_moe":
        c["terrain_estimator"] = {"n_input": 6, "encoder_hidden": [7, 5], "n_latent": 3, "decoder_hidden": [5]}
    if variant == "base":
        c["actor_hidden"], c["critic_hidden"] = [13, 9], [10, 7]
    else:
        c["n_experts"] = 3
        c["gate_hidden"] = [9]
        c["actor_hidden"], c["critic_hidden"] = [11, 7], [8, 6]
    if variant == "cmoe":
        c["contrastive"] = {"gate_projector_hidden": [6], "terrain_projector_hidden": [6],
                            "n_embedding": 4, "n_prototypes": 5}
    return c


def inputs(model, B):
    L = model.L
    n_actor = L["actor"][-1]["offset"] + L["actor"][-1]["size"]
    n_critic = L["critic"][-1]["offset"] + L["critic"][-1]["size"]
    obs = torch.randn(B, n_actor, dtype=DT)
    critic = torch.randn(B, n_critic, dtype=DT)
    next_critic = torch.randn(B, n_critic, dtype=DT)
    return obs, critic, next_critic


def forward_case(model, obs, critic):
    mean, w = model.act_mean(obs)
    value = model.evaluate(critic, w)
    mu, log_var, vel = model.state_estimator.encode(obs[:, :model.history])
    out = {"actor_obs": t(obs), "critic_obs": t(critic), "mean": t(mean), "gate_weights": t(w),
           "value": t(value), "state_mu": t(mu), "state_log_var": t(log_var), "state_velocity": t(vel)}
    if model.variant != "vanilla_moe":
        out["terrain_latent"] = t(model.terrain_estimator.encode(obs[:, -model.n_heights:]))
    return out


def small_case(variant, B=4):
    c = small_config(variant)
    model = hashed.fill_module(cmoe_twin.ActorCritic(c))
    obs, critic, next_critic = inputs(model, B)
    case = {"config": c}
    case.update(forward_case(model, obs, critic))

    # policy and value gradients
    model.zero_grad()
    mean, w = model.act_mean(obs)
    value = model.evaluate(critic, w)
    d_mean = torch.randn_like(mean)
    d_value = torch.randn_like(value)
    ((mean * d_mean).sum() + (value * d_value).sum()).backward()
    case["d_mean"], case["d_value"] = t(d_mean), t(d_value)
    case["grads"] = {k: t(p.grad) for k, p in model.named_parameters() if p.grad is not None}

    # L_CS with given noise (authors' targets: critic[45:48]-like slice, next_critic[3:48]-like)
    L = model.L
    vel_at = next(x["offset"] for x in L["critic"] if x["name"] == "base_lin_vel")
    cmd = 3
    se = model.state_estimator
    eps = torch.rand(B, c["state_estimator"]["n_latent"], dtype=DT)
    model.zero_grad()
    total, terms = se.loss(obs[:, :model.history], critic[:, vel_at:vel_at + 3],
                           next_critic[:, cmd:vel_at + 3], eps, beta=0.005)
    total.backward()
    case["next_critic_obs"] = t(next_critic)
    case["vae"] = {"eps": t(eps), "beta": 0.005, "total": float(total),
                   **{k: float(v) for k, v in terms.items()},
                   "grads": {"state_estimator." + k: t(p.grad) for k, p in se.named_parameters()}}
    if variant != "vanilla_moe":
        te = model.terrain_estimator
        h = obs[:, -model.n_heights:]
        model.zero_grad()
        lae = te.loss(h, h)
        lae.backward()
        case["ae"] = {"loss": float(lae),
                      "grads": {"terrain_estimator." + k: t(p.grad) for k, p in te.named_parameters()
                                if p.grad is not None}}
    return case


def official_case(variant, B=2):
    model = hashed.fill_module(cmoe_twin.ActorCritic(cmoe_twin.official_config(variant)))
    obs, critic, _ = inputs(model, B)
    with torch.no_grad():
        return forward_case(model, obs, critic)


def exported_case(out_dir):
    c = small_config("cmoe")
    torch.manual_seed(99)
    model = cmoe_twin.ActorCritic(c)  # PyTorch's default initialisation
    with tempfile.TemporaryDirectory() as d:
        ckpt = os.path.join(d, "model_42.pt")
        torch.save({"model_state_dict": model.state_dict(), "iter": 42}, ckpt)
        path = os.path.join(out_dir, "exported_small_cmoe.json")
        export_checkpoint.export(ckpt, path, height_grid=(3, 2))
    obs, critic, _ = inputs(model, 3)
    with torch.no_grad():
        return forward_case(model, obs, critic)


def policy_case(out_dir):
    """A small 12-action CMoE (the G1's joints) exported as a policy file: the G1 spec and the
    twin's action on a test observation, which the C++ loader must reproduce."""
    c = small_config("cmoe")
    c["observation"].update({"n_actions": 12, "history": 2})
    c["state_estimator"].update({"n_input": 90, "n_target": 45})
    torch.manual_seed(7)
    model = cmoe_twin.ActorCritic(c)
    with tempfile.TemporaryDirectory() as d:
        ckpt = os.path.join(d, "model_7.pt")
        torch.save({"model_state_dict": model.state_dict(), "iter": 7}, ckpt)
        export_checkpoint.export(ckpt, os.path.join(out_dir, "exported_small_policy.json"), height_grid=(3, 2), policy=True)


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "tests", "golden")
    g = {"generator": "tools/golden/make_network_golden.py", "torch_version": torch.__version__,
         "small": {v: small_case(v) for v in ("cmoe", "vanilla_moe", "base")},
         "official": {v: official_case(v) for v in ("cmoe", "vanilla_moe", "base")},
         "exported": exported_case(out_dir)}
    policy_case(out_dir)  # (after every draw the fixtures above make)
    with open(os.path.join(out_dir, "network.json"), "w") as f:
        json.dump(g, f, indent=None, separators=(",", ":"))
        f.write("\n")
    print("wrote network.json, exported_small_cmoe.json and exported_small_policy.json")


if __name__ == "__main__":
    main()
