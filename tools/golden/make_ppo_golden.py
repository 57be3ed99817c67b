#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Generates tests/golden/ppo.json from the PyTorch twin of rsl_rl's GAE and the authors' CMoE
PPO update (tools/python/cmoe_ppo_twin.py):

    /usr/bin/python3 tools/golden/make_ppo_golden.py [output.json]

gae      T = 5, N = 3 random rewards and values with some dones: returns, advantages and the
         batch-normalised advantages (float64)
losses   B = 16 log-probabilities, advantages and values, built so that ratios and value changes
         fall inside, outside and exactly on the clip range: L_surr, L_V (clipped and plain) and
         their autograd gradients (float64)
update_imitation.<variant>  cmoe and base as update.<variant>, with imitation_coef 0.5 and
         expert labels old_mu + N(0, 1): the loss gains 0.5 F.mse_loss(mu, expert)
update.<variant>  the small networks of network.json (hashed weights) in float64; 24 samples
         (N = 4, T = 6) of random data, 2 epochs x 2 minibatches, a fixed permutation and fixed
         reparameterisation noise: the parameters after the update and every step's record
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "python"))
sys.path.insert(0, HERE)

import torch  # noqa: E402

import cmoe_ppo_twin  # noqa: E402
import cmoe_twin  # noqa: E402
import hashed  # noqa: E402
from make_network_golden import small_config  # noqa: E402

D = torch.float64


def t(x):
    x = x.detach().to(torch.float64).contiguous()
    return {"shape": list(x.shape), "data": [float(v) for v in x.flatten().tolist()]}


def gae_case():
    g = torch.Generator().manual_seed(1)
    T, N = 5, 3
    rewards = torch.randn(T, N, generator=g, dtype=D)
    values = torch.randn(T, N, generator=g, dtype=D)
    dones = torch.zeros(T, N, dtype=D)
    dones[1, 0] = dones[3, 2] = dones[4, 1] = 1.0
    last = torch.randn(N, generator=g, dtype=D)
    ret, adv, norm = cmoe_ppo_twin.gae(rewards, values, dones, last, 0.99, 0.95)
    return {"T": T, "N": N, "gamma": 0.99, "lambda": 0.95, "rewards": t(rewards), "values": t(values),
            "dones": t(dones), "last_values": t(last), "returns": t(ret), "advantages": t(adv),
            "normalized_advantages": t(norm)}


def loss_case():
    g = torch.Generator().manual_seed(2)
    B, clip = 16, 0.2
    old_logp = torch.randn(B, generator=g, dtype=D)
    # ratios: inside, beyond both ends, and exactly on them
    log_ratio = torch.randn(B, generator=g, dtype=D) * 0.3
    logp = (old_logp + log_ratio)
    adv = torch.randn(B, generator=g, dtype=D)
    adv[3] = 0.0
    old_v = torch.randn(B, generator=g, dtype=D)
    dv = torch.randn(B, generator=g, dtype=D) * 0.3
    dv[5], dv[6] = 0.2, -0.2  # on the value clip boundary
    value = old_v + dv
    ret = old_v + torch.randn(B, generator=g, dtype=D)
    ret[7] = value[7]  # zero error
    out = {"B": B, "clip": clip, "log_prob": t(logp), "old_log_prob": t(old_logp), "advantages": t(adv),
           "values": t(value), "old_values": t(old_v), "returns": t(ret)}
    lp = logp.clone().requires_grad_()
    s = cmoe_ppo_twin.surrogate_loss(lp, old_logp, adv, clip)
    s.backward()
    out["surrogate"] = float(s)
    out["d_log_prob"] = t(lp.grad)
    out["clip_fraction"] = float(((torch.exp(logp - old_logp) - 1.0).abs() > clip).double().mean())
    for clipped in (True, False):
        v = value.clone().requires_grad_()
        L = cmoe_ppo_twin.value_loss(v, old_v, ret, clip, clipped)
        L.backward()
        key = "clipped" if clipped else "plain"
        out["value_" + key] = float(L)
        out["d_value_" + key] = t(v.grad)
    return out


def update_case(variant, imitation_coef=0.0):
    c = small_config(variant)
    model = hashed.fill_module(cmoe_twin.ActorCritic(c)).to(D)
    g = torch.Generator().manual_seed(3)
    N, T = 4, 6
    n = N * T
    L = model.L
    n_actor = L["actor"][-1]["offset"] + L["actor"][-1]["size"]
    n_critic = L["critic"][-1]["offset"] + L["critic"][-1]["size"]
    nz = c["state_estimator"]["n_latent"]
    obs = torch.randn(n, n_actor, generator=g, dtype=D)
    critic = torch.randn(n, n_critic, generator=g, dtype=D)
    next_critic = torch.randn(n, n_critic, generator=g, dtype=D)
    with torch.no_grad():
        mean, w = model.act_mean(obs)
        old_values = model.evaluate(critic, w).squeeze(-1) + 0.1 * torch.randn(n, generator=g, dtype=D)
    old_mu = mean + 0.05 * torch.randn(mean.shape, generator=g, dtype=D)
    old_sigma = model.std.detach().expand_as(old_mu) * (1.0 + 0.1 * torch.rand(old_mu.shape, generator=g, dtype=D))
    actions = old_mu + old_sigma * torch.randn(old_mu.shape, generator=g, dtype=D)
    old_logp = torch.distributions.Normal(old_mu, old_sigma).log_prob(actions).sum(dim=-1)
    returns = old_values + torch.randn(n, generator=g, dtype=D)
    adv = torch.randn(n, generator=g, dtype=D)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    data = {"obs": obs, "critic": critic, "next_critic": next_critic, "actions": actions, "old_mu": old_mu,
            "old_sigma": old_sigma, "old_logp": old_logp, "old_values": old_values, "returns": returns,
            "advantages": adv}
    cfg = {"n_epochs": 2, "n_minibatches": 2, "clip": 0.2, "learning_rate": 1e-3, "desired_kl": 0.01,
           "value_coef": 1.0, "entropy_coef": 0.01, "max_grad_norm": 1.0, "kld_weight": 0.005,
           "terrain_target": "input"}
    if imitation_coef != 0.0:  # labels drawn after the case's other data, so those stay the same
        cfg["imitation_coef"] = imitation_coef
    perm = torch.randperm(n, generator=g).tolist()
    mb = n // cfg["n_minibatches"]
    noise = {}
    out_noise = []
    for epoch in range(cfg["n_epochs"]):
        for k in range(cfg["n_minibatches"]):
            for kind in ("policy", "state", "contrastive"):
                e = torch.rand(mb, nz, generator=g, dtype=D)  # the authors' U[0, 1)
                noise[(kind, epoch, k)] = e
                out_noise.append({"kind": kind, "epoch": epoch, "minibatch": k, "eps": t(e)})
    if imitation_coef != 0.0:
        data["expert"] = old_mu + torch.randn(old_mu.shape, generator=g, dtype=D)
    records = cmoe_ppo_twin.cmoe_ppo_update(model, data, perm, noise, cfg)
    return {"config": c, "ppo": cfg, "n_envs": N, "n_steps": T,
            "data": {k: t(v) for k, v in data.items()}, "permutation": perm, "noise": out_noise,
            "records": records,
            "parameters": {k: t(p) for k, p in model.named_parameters()}}


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "tests", "golden", "ppo.json")
    g = {"generator": "tools/golden/make_ppo_golden.py", "torch_version": torch.__version__,
         "gae": gae_case(), "losses": loss_case(),
         "update": {v: update_case(v) for v in ("cmoe", "vanilla_moe", "base")},
         "update_imitation": {v: update_case(v, 0.5) for v in ("cmoe", "base")}}
    with open(out, "w") as f:
        json.dump(g, f, separators=(",", ":"))
        f.write("\n")
    print("wrote ppo.json")


if __name__ == "__main__":
    main()
