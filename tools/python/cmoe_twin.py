# SPDX-License-Identifier: BSD-3-Clause
"""PyTorch twin of the CMoE networks, with the module structure and state_dict keys of the
authors' code (rsl_rl/modules/cmoe_actor_critic.py, state_estimator.py, terrain_estimator.py,
expert_actor_critic.py), written from their description. It is the independent reference the
C++ library is tested against, and the shape checker of the checkpoint exporter.

Run under Debian's interpreter (/usr/bin/python3), which sees python3-torch.

Keys (CMoE):
  state_estimator.{encoder.{0,2,4},fc_mu,fc_var,fc_explicit,decoder.{0,2,4,6}}.{weight,bias}
  terrain_estimator.{encoder.{0,2,4},fc_mu,fc_var,decoder.{0,2,4,6}}.{weight,bias}
  experts.{i}.actor.{0,2,4,6}.*, experts.{i}.critic.{0,2,4,6}.*, experts.{i}.std
  gating_network.{0,2}.*, gate_projector.{0,2,4}.*, terrain_projector.{0,2,4}.*,
  prototypes.weight, std
Vanilla MoE drops terrain_estimator, the projectors and the prototypes; Base has
state_estimator, terrain_estimator, actor.*, critic.*, std.
"""
import math

import torch
import torch.nn as nn
import torch.nn.functional as F

ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}


def official_config(variant="cmoe"):
    """The authors' sizes, in the cmoe model-file config format (without the layout)."""
    c = {
        "variant": variant,
        "activation": "elu",
        "observation": {"n_actions": 12, "history": 10, "height_rows": 11, "height_cols": 7,
                        "command_lin_vel_scale": 2.0, "command_yaw_rate_scale": 0.25,
                        "ang_vel_scale": 0.25, "gravity_scale": 1.0, "dof_pos_scale": 1.0,
                        "dof_vel_scale": 0.05, "action_scale": 1.0, "lin_vel_scale": 2.0,
                        "height_scale": 5.0, "critic_disturbance": True},
        "state_estimator": {"n_input": 450, "encoder_hidden": [128, 64, 32], "n_latent": 16,
                            "n_velocity": 3, "decoder_hidden": [32, 64, 128], "n_target": 45},
        "terrain_estimator": {"n_input": 77, "encoder_hidden": [128, 64, 32], "n_latent": 16,
                              "decoder_hidden": [32, 64, 128]},
        "n_experts": 5,
        "gate_hidden": [128],
        "actor_hidden": [512, 256, 128],
        "critic_hidden": [512, 256, 128],
        "contrastive": {"gate_projector_hidden": [128, 64], "terrain_projector_hidden": [128, 64],
                        "n_embedding": 16, "n_prototypes": 32},
        "init_std": 1.0,
    }
    if variant == "vanilla_moe":
        del c["terrain_estimator"], c["contrastive"]
    elif variant == "base":
        del c["gate_hidden"], c["contrastive"]
        c["n_experts"] = 1
        c["actor_hidden"] = [1024, 768, 384]
        c["critic_hidden"] = [1024, 768, 320]
    return c


def layout(c):
    """Offsets of the observation vectors (the C++ ObservationLayout)."""
    o = c["observation"]
    n = o["n_actions"]
    frame_terms = [("command_lin_vel", 2, o["command_lin_vel_scale"]),
                   ("command_yaw_rate", 1, o["command_yaw_rate_scale"]),
                   ("base_ang_vel", 3, o["ang_vel_scale"]),
                   ("projected_gravity", 3, o["gravity_scale"]),
                   ("dof_pos", n, o["dof_pos_scale"]),
                   ("dof_vel", n, o["dof_vel_scale"]),
                   ("last_action", n, o["action_scale"])]

    def terms(lst):
        out, at = [], 0
        for name, size, scale in lst:
            out.append({"name": name, "offset": at, "size": size, "scale": float(scale)})
            at += size
        return out

    frame = sum(t[1] for t in frame_terms)
    n_heights = o["height_rows"] * o["height_cols"]
    history = o["history"] * frame
    critic = [("frame", frame, 1.0), ("base_lin_vel", 3, o["lin_vel_scale"])]
    if o["critic_disturbance"]:
        critic.append(("disturbance_force", 3, 1.0))
    critic.append(("heights", n_heights, o["height_scale"]))
    se = c["state_estimator"]
    policy = [("frame", frame, 1.0), ("velocity_estimate", se["n_velocity"], 1.0),
              ("state_latent", se["n_latent"], 1.0), ("heights", n_heights, 1.0)]
    if c["variant"] != "vanilla_moe":
        policy.append(("terrain_latent", c["terrain_estimator"]["n_latent"], 1.0))
    return {"frame": terms(frame_terms),
            "actor": terms([("history", history, 1.0), ("heights", n_heights, o["height_scale"])]),
            "critic": terms(critic),
            "policy_input": terms(policy)}


def mlp(dims, act, last_act=False):
    layers = []
    for k in range(len(dims) - 1):
        layers.append(nn.Linear(dims[k], dims[k + 1]))
        if k < len(dims) - 2 or last_act:
            layers.append(ACTIVATIONS[act]())
    return nn.Sequential(*layers)


class StateEstimator(nn.Module):
    """β-VAE: encoder (ELU after every layer), heads mu / log_var / velocity, decoder of [z, v]."""

    def __init__(self, se, act):
        super().__init__()
        h = se["encoder_hidden"]
        self.encoder = mlp([se["n_input"]] + h, act, last_act=True)
        self.fc_mu = nn.Linear(h[-1], se["n_latent"])
        self.fc_var = nn.Linear(h[-1], se["n_latent"])
        self.fc_explicit = nn.Linear(h[-1], se["n_velocity"])
        self.decoder = mlp([se["n_latent"] + se["n_velocity"]] + se["decoder_hidden"] + [se["n_target"]], act)
        self.n_input = se["n_input"]

    def encode(self, history):
        h = self.encoder(history)
        return self.fc_mu(h), self.fc_var(h), self.fc_explicit(h)

    def loss(self, history, velocity_target, next_target, eps, beta=0.005):
        """L_CS as the authors' update() computes it, with the noise given."""
        mu, log_var, v = self.encode(history)
        z = eps * torch.exp(0.5 * log_var) + mu
        pred = self.decoder(torch.cat((z, v), dim=1))
        recons = F.mse_loss(pred, next_target)
        kld = torch.mean(-0.5 * torch.sum(1 + log_var - mu ** 2 - log_var.exp(), dim=1), dim=0)
        velocity = F.mse_loss(v, velocity_target)
        total = velocity + recons + beta * kld
        return total, {"velocity": velocity, "reconstruction": recons, "kld": kld}


class TerrainEstimator(nn.Module):
    """Autoencoder of the height map; fc_var exists in the authors' module but is unused."""

    def __init__(self, te, act):
        super().__init__()
        h = te["encoder_hidden"]
        self.encoder = mlp([te["n_input"]] + h, act, last_act=True)
        self.fc_mu = nn.Linear(h[-1], te["n_latent"])
        self.fc_var = nn.Linear(h[-1], te["n_latent"])
        self.decoder = mlp([te["n_latent"]] + te["decoder_hidden"] + [te["n_input"]], act)

    def encode(self, heights):
        return self.fc_mu(self.encoder(heights))

    def loss(self, heights, target):
        return F.mse_loss(self.decoder(self.encode(heights)), target)


class Expert(nn.Module):
    def __init__(self, n_in, n_critic, n_act, actor_hidden, critic_hidden, act, init_std):
        super().__init__()
        self.actor = mlp([n_in] + actor_hidden + [n_act], act)
        self.critic = mlp([n_critic] + critic_hidden + [1], act)
        self.std = nn.Parameter(init_std * torch.ones(n_act))


class ActorCritic(nn.Module):
    """CMoE, Vanilla MoE or Base, from a cmoe config dict."""

    def __init__(self, c):
        super().__init__()
        self.config = c
        self.variant = c["variant"]
        act = c["activation"]
        L = layout(c)
        self.L = L
        o = c["observation"]
        self.frame = L["frame"][-1]["offset"] + L["frame"][-1]["size"]
        self.history = L["actor"][0]["size"]
        self.n_heights = L["actor"][1]["size"]
        n_in = L["policy_input"][-1]["offset"] + L["policy_input"][-1]["size"]
        n_critic = L["critic"][-1]["offset"] + L["critic"][-1]["size"]
        n_act = o["n_actions"]
        self.state_estimator = StateEstimator(c["state_estimator"], act)
        if self.variant != "vanilla_moe":
            self.terrain_estimator = TerrainEstimator(c["terrain_estimator"], act)
        if self.variant == "base":
            self.actor = mlp([n_in] + c["actor_hidden"] + [n_act], act)
            self.critic = mlp([n_critic] + c["critic_hidden"] + [1], act)
        else:
            self.experts = nn.ModuleList([
                Expert(n_in, n_critic, n_act, c["actor_hidden"], c["critic_hidden"], act, c["init_std"])
                for _ in range(c["n_experts"])])
            self.gating_network = nn.Sequential(*mlp([n_in] + c["gate_hidden"] + [c["n_experts"]], act),
                                                nn.Softmax(dim=1))
        if self.variant == "cmoe":
            k = c["contrastive"]
            self.gate_projector = mlp([c["n_experts"]] + k["gate_projector_hidden"] + [k["n_embedding"]], act)
            self.terrain_projector = mlp(
                [self.n_heights + c["terrain_estimator"]["n_latent"]] + k["terrain_projector_hidden"]
                + [k["n_embedding"]], act)
            self.prototypes = nn.Embedding(k["n_prototypes"], k["n_embedding"])
        self.std = nn.Parameter(c["init_std"] * torch.ones(n_act))

    def policy_input(self, obs, eps=None):
        """[o_t, v̂, z_H, heights, z_E] with the estimators' outputs detached. z_H = mu
        (evaluation mode), or with eps the training-mode sample eps * exp(log_var / 2) + mu."""
        with torch.no_grad():
            mu, log_var, v = self.state_estimator.encode(obs[:, :self.history])
            z = mu if eps is None else eps * torch.exp(0.5 * log_var) + mu
        parts = [obs[:, :self.frame], v, z, obs[:, -self.n_heights:]]
        if self.variant != "vanilla_moe":
            with torch.no_grad():
                parts.append(self.terrain_estimator.encode(obs[:, -self.n_heights:]))
        return torch.cat(parts, dim=-1)

    def act_mean(self, obs, eps=None):
        """Action mean and gate weights (ones for Base)."""
        return self.act_from_input(self.policy_input(obs, eps))

    def act_from_input(self, x):
        """act_mean from the policy input (policy_input's), for a caller that needs it again."""
        if self.variant == "base":
            return self.actor(x), torch.ones(x.shape[0], 1)
        w = self.gating_network(x)
        means = torch.stack([e.actor(x) for e in self.experts], dim=1)
        return (means * w.unsqueeze(2)).sum(dim=1), w

    def evaluate(self, critic_obs, gate_weights):
        """Value mixed with detached gate weights (the authors' evaluate)."""
        if self.variant == "base":
            return self.critic(critic_obs)
        values = torch.stack([e.critic(critic_obs) for e in self.experts], dim=1)
        return (values * gate_weights.detach().unsqueeze(2)).sum(dim=1)


# ---- the contrastive loss, as the authors' compute_contrastive_loss and sinkhorn ----
@torch.no_grad()
def sinkhorn(out, eps=0.05, iters=3):
    """The authors' Sinkhorn-Knopp on scores (B x K); returns q (B x K), rows summing to 1."""
    Q = torch.exp(out / eps).T
    K, B = Q.shape[0], Q.shape[1]
    Q /= Q.sum()
    for _ in range(iters):
        Q /= torch.sum(Q, dim=1, keepdim=True)
        Q /= K
        Q /= torch.sum(Q, dim=0, keepdim=True)
        Q /= B
    return (Q * B).T


def contrastive_loss(model, obs, temperature=0.2, per_sample=False, eps=None, x=None):
    """compute_contrastive_loss of the authors' CMoEActorCritic, on a twin. Normalises the
    prototypes in place first (as they do), and returns the loss and the gate weights (with
    retain_grad so that dL/dw can be read). x: the policy input of obs where the caller has it
    (policy_input(obs, eps)), so that the estimators are not run again."""
    if x is None:
        x = model.policy_input(obs, eps)
    gate = model.gating_network(x.detach())
    gate.retain_grad()
    h_in = torch.cat((obs[:, -model.n_heights:], x[:, -model.config["terrain_estimator"]["n_latent"]:]), dim=-1).detach()
    gz = F.normalize(model.gate_projector(gate), dim=-1, p=2)
    hz = F.normalize(model.terrain_projector(h_in), dim=-1, p=2)
    with torch.no_grad():
        w = F.normalize(model.prototypes.weight.data.clone(), dim=-1, p=2)
        model.prototypes.weight.copy_(w)
    s_g = gz @ model.prototypes.weight.T
    s_e = hz @ model.prototypes.weight.T
    with torch.no_grad():
        q_g = sinkhorn(s_g)
        q_e = sinkhorn(s_e)
    lp_g = F.log_softmax(s_g / temperature, dim=-1)
    lp_e = F.log_softmax(s_e / temperature, dim=-1)
    terms = q_g * lp_e + q_e * lp_g
    loss = -0.5 * (terms.sum(dim=-1).mean() if per_sample else terms.mean())
    return loss, gate
