# SPDX-License-Identifier: BSD-3-Clause
"""PyTorch twin of rsl_rl's GAE and of the authors' CMoE PPO update (algorithms/cmoe_ppo.py with
CMoEActorCritic.update_estimators and compute_contrastive_loss), on the networks of
cmoe_twin.py, with every random draw supplied by the caller so a C++ run can replay it.

Samples are flattened step-major (index t * N + e), as the C++ storage holds them.
"""
import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.distributions import Normal

import cmoe_twin


def gae(rewards, values, dones, last_values, gamma, lam):
    """rsl_rl RolloutStorage.compute_returns on (T, N) tensors; returns (returns, advantages,
    normalised advantages)."""
    T = rewards.shape[0]
    returns = torch.zeros_like(rewards)
    advantage = 0
    for step in reversed(range(T)):
        next_values = last_values if step == T - 1 else values[step + 1]
        next_is_not_terminal = 1.0 - dones[step]
        delta = rewards[step] + next_is_not_terminal * gamma * next_values - values[step]
        advantage = delta + next_is_not_terminal * gamma * lam * advantage
        returns[step] = advantage + values[step]
    advantages = returns - values
    normalized = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    return returns, advantages, normalized


def surrogate_loss(logp, old_logp, advantages, clip):
    ratio = torch.exp(logp - old_logp)
    surrogate = -advantages * ratio
    surrogate_clipped = -advantages * torch.clamp(ratio, 1.0 - clip, 1.0 + clip)
    return torch.max(surrogate, surrogate_clipped).mean()


def value_loss(value, old_value, returns, clip, clipped=True):
    if not clipped:
        return (returns - value).pow(2).mean()
    value_clipped = old_value + (value - old_value).clamp(-clip, clip)
    return torch.max((value - returns).pow(2), (value_clipped - returns).pow(2)).mean()


def policy_parameters(model):
    """Every parameter the main optimiser moves: not the estimators' (their outputs are
    detached, so the main loss gives them zero gradient) and not the experts' unused std."""
    out = []
    for name, p in model.named_parameters():
        if name.startswith("state_estimator.") or name.startswith("terrain_estimator."):
            continue
        if name.startswith("experts.") and name.endswith(".std"):
            continue
        out.append(p)
    return out


def cmoe_ppo_update(model, data, perm, noise, cfg):
    """One update. data: dict of (n_samples, .) tensors obs, critic, next_critic, actions,
    old_mu, old_sigma, old_logp, old_values, returns, advantages (and expert, the imitation
    labels, when cfg's imitation_coef is not 0). perm: sample order. noise:
    dict (kind, epoch, k) -> (mb, n_latent) tensor, kind in policy / state / contrastive.
    Returns per-step records."""
    L = model.L
    hist = model.history
    n_h = model.n_heights
    vel = next(t["offset"] for t in L["critic"] if t["name"] == "base_lin_vel")
    c_heights = next(t["offset"] for t in L["critic"] if t["name"] == "heights")
    n_cmd = 3
    lr = cfg["learning_rate"]
    params = policy_parameters(model)
    opt = torch.optim.Adam(params, lr=lr)
    se_opt = torch.optim.Adam(model.state_estimator.parameters(), lr=lr)
    has_te = model.variant != "vanilla_moe"
    if has_te:
        te_opt = torch.optim.Adam(model.terrain_estimator.parameters(), lr=lr)
    n = len(perm)
    mb = n // cfg["n_minibatches"]
    records = []
    for epoch in range(cfg["n_epochs"]):
        for k in range(cfg["n_minibatches"]):
            idx = torch.tensor(perm[k * mb:(k + 1) * mb])
            o, c, nc = data["obs"][idx], data["critic"][idx], data["next_critic"][idx]
            a = data["actions"][idx]
            old_mu, old_sigma = data["old_mu"][idx], data["old_sigma"][idx]
            old_logp, old_v = data["old_logp"][idx], data["old_values"][idx]
            ret, adv = data["returns"][idx], data["advantages"][idx]

            mean, w = model.act_mean(o, noise[("policy", epoch, k)])
            dist = Normal(mean, model.std)
            logp = dist.log_prob(a).sum(dim=-1)
            value = model.evaluate(c, w).squeeze(-1)
            entropy = dist.entropy().sum(dim=-1)
            mu, sigma = dist.mean, dist.stddev
            with torch.no_grad():
                kl = torch.sum(torch.log(sigma / old_sigma + 1.e-5)
                               + (torch.square(old_sigma) + torch.square(old_mu - mu)) / (2.0 * torch.square(sigma))
                               - 0.5, axis=-1)
                kl_mean = float(torch.mean(kl))
                if kl_mean > cfg["desired_kl"] * 2.0:
                    lr = max(1e-5, lr / 1.5)
                elif 0.0 < kl_mean < cfg["desired_kl"] / 2.0:
                    lr = min(1e-2, lr * 1.5)
            for o_ in ([opt, se_opt] + ([te_opt] if has_te else [])):
                for g in o_.param_groups:
                    g["lr"] = lr

            se_total, se_parts = model.state_estimator.loss(
                o[:, :hist], c[:, vel:vel + 3], nc[:, n_cmd:vel + 3], noise[("state", epoch, k)],
                beta=cfg["kld_weight"])
            se_opt.zero_grad()
            se_total.backward()
            nn.utils.clip_grad_norm_(model.state_estimator.parameters(), 10.0)
            se_opt.step()
            te_loss = torch.zeros(())
            if has_te:
                heights = o[:, -n_h:]
                target = heights if cfg["terrain_target"] == "input" else c[:, c_heights:c_heights + n_h]
                te_loss = model.terrain_estimator.loss(heights, target)
                te_opt.zero_grad()
                te_loss.backward()
                nn.utils.clip_grad_norm_(model.terrain_estimator.parameters(), 10.0)
                te_opt.step()

            closs = torch.zeros(())
            if model.variant == "cmoe":
                closs, _ = cmoe_twin.contrastive_loss(model, o, eps=noise[("contrastive", epoch, k)])

            surr = surrogate_loss(logp, old_logp, adv, cfg["clip"])
            vloss = value_loss(value, old_v, ret, cfg["clip"])
            loss = surr + cfg["value_coef"] * vloss - cfg["entropy_coef"] * entropy.mean() + closs
            imitation = torch.zeros(())
            if cfg.get("imitation_coef", 0.0) != 0.0:
                imitation = F.mse_loss(mean, data["expert"][idx])
                loss = loss + cfg["imitation_coef"] * imitation
            opt.zero_grad()
            loss.backward()
            norm = nn.utils.clip_grad_norm_(params, cfg["max_grad_norm"])
            opt.step()
            records.append({"surrogate": float(surr), "value": float(vloss), "entropy": float(entropy.mean()),
                            "contrastive": float(closs), "state_estimator": float(se_total),
                            "terrain_estimator": float(te_loss), "kl_mean": kl_mean, "lr": lr,
                            "grad_norm": float(norm), "total": float(loss), "imitation": float(imitation)})
    return records
