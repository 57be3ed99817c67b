#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""PyTorch peer of bench_ppo_update: the authors' CMoE PPO update (tools/python/cmoe_ppo_twin.py,
float32, CPU) on the official-size network of a variant, for N environments x 24 steps, one
epoch of 4 minibatches per timed update.

    torch_ppo_update.py THREADS N_ENVS REPS [VARIANT]

Prints one JSON object: seconds per update (median, p99, max) and samples per second. The BLAS
torch uses is the system's libblas.so.3 (OpenBLAS when libopenblas is installed)."""
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools", "python"))

import torch  # noqa: E402

import cmoe_ppo_twin  # noqa: E402
import cmoe_twin  # noqa: E402


def main():
    threads = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    n_envs = int(sys.argv[2]) if len(sys.argv) > 2 else 1024
    reps = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    variant = sys.argv[4] if len(sys.argv) > 4 else "cmoe"
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    c = cmoe_twin.official_config(variant)
    model = cmoe_twin.ActorCritic(c)
    L = model.L
    T, n_mb = 24, 4
    n = n_envs * T
    n_actor = L["actor"][-1]["offset"] + L["actor"][-1]["size"]
    n_critic = L["critic"][-1]["offset"] + L["critic"][-1]["size"]
    n_act = c["observation"]["n_actions"]
    nz = c["state_estimator"]["n_latent"]
    with torch.no_grad():
        obs = torch.randn(n, n_actor)
        critic = torch.randn(n, n_critic)
        mu = torch.randn(n, n_act) * 0.1
        sigma = torch.ones(n, n_act)
        actions = mu + sigma * torch.randn(n, n_act)
        data = {"obs": obs, "critic": critic, "next_critic": torch.randn(n, n_critic), "actions": actions,
                "old_mu": mu, "old_sigma": sigma,
                "old_logp": torch.distributions.Normal(mu, sigma).log_prob(actions).sum(-1),
                "old_values": torch.randn(n), "returns": torch.randn(n), "advantages": torch.randn(n)}
    cfg = {"n_epochs": 1, "n_minibatches": n_mb, "clip": 0.2, "learning_rate": 1e-3, "desired_kl": 0.01,
           "value_coef": 1.0, "entropy_coef": 0.01, "max_grad_norm": 1.0, "kld_weight": 0.005,
           "terrain_target": "input"}
    mb = n // n_mb
    noise = {(k, 0, m): torch.rand(mb, nz) for k in ("policy", "state", "contrastive") for m in range(n_mb)}
    perm = torch.randperm(n).tolist()
    cmoe_ppo_twin.cmoe_ppo_update(model, data, perm, noise, cfg)  # warm-up
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        cmoe_ppo_twin.cmoe_ppo_update(model, data, perm, noise, cfg)
        ts.append(time.perf_counter() - t0)
    ts.sort()
    med = statistics.median(ts)
    print(json.dumps({"peer": "PyTorch " + torch.__version__ + " (python3-torch)", "threads": threads,
                      "variant": variant, "n_envs": n_envs, "samples": n, "minibatch": mb,
                      "median_s": med, "p99_s": ts[min(len(ts) - 1, int(0.99 * (len(ts) - 1) + 0.5))],
                      "max_s": ts[-1], "samples_per_s": n / med, "reps": reps}))


if __name__ == "__main__":
    main()
