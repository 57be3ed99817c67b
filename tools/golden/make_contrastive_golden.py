#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Generates tests/golden/contrastive.json from the authors' Sinkhorn-Knopp and contrastive loss
(tools/python/cmoe_twin.py):

    /usr/bin/python3 tools/golden/make_contrastive_golden.py [output.json]

sinkhorn.small       K = 5, B = 7, hashed scores in [-1, 1] ("sinkhorn.small"): q in full
sinkhorn.minibatch   K = 32, B = 24576 (the official minibatch), hashed scores in [-1, 1]
                     ("sinkhorn.minibatch"): q at 1024 sampled entries, its first and last
                     sample, and every prototype's total
sinkhorn.large       K = 8, B = 50, hashed scores in [-30, 30] ("sinkhorn.large"), computed in
                     float64 (float32 overflows there: exp(600)); q in full
loss.<reduction>     the small CMoE of network.json with hashed weights, B = 6: the loss and the
                     gradients of both projectors, the prototypes, the gate and dL/dw
Scores are stored by the rule: value = 2u - 1 (times 30 for "large") with u the hashed uniform
of (name, row-major index of the B x K torch tensor).
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "python"))
sys.path.insert(0, HERE)

import torch  # noqa: E402

import cmoe_twin  # noqa: E402
import hashed  # noqa: E402
from make_network_golden import small_config  # noqa: E402

torch.manual_seed(4)


def t(x):
    x = x.detach().to(torch.float64).contiguous()
    return {"shape": list(x.shape), "data": [float(v) for v in x.flatten().tolist()]}


def scores(name, B, K, scale=1.0, dtype=torch.float32):
    u = torch.from_numpy(hashed.uniform(name, B * K)).reshape(B, K)
    return ((2.0 * u - 1.0).to(torch.float32) * scale).to(dtype)


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "tests", "golden", "contrastive.json")
    g = {"generator": "tools/golden/make_contrastive_golden.py", "torch_version": torch.__version__}

    s = scores("sinkhorn.small", 7, 5)
    g["sinkhorn_small"] = {"K": 5, "B": 7, "q": t(cmoe_twin.sinkhorn(s))}

    B, K = 24576, 32
    q = cmoe_twin.sinkhorn(scores("sinkhorn.minibatch", B, K))
    idx_b = torch.randint(0, B, (1024,))
    idx_k = torch.randint(0, K, (1024,))
    g["sinkhorn_minibatch"] = {"K": K, "B": B, "sample_b": idx_b.tolist(), "sample_k": idx_k.tolist(),
                               "q_samples": [float(v) for v in q[idx_b, idx_k].tolist()],
                               "q_first": t(q[0]), "q_last": t(q[-1]),
                               "prototype_totals": t(q.to(torch.float64).sum(dim=0))}

    s64 = scores("sinkhorn.large", 50, 8, scale=30.0, dtype=torch.float64)
    q32 = cmoe_twin.sinkhorn(s64.to(torch.float32))
    g["sinkhorn_large"] = {"K": 8, "B": 50, "scale": 30.0, "q": t(cmoe_twin.sinkhorn(s64)),
                           "float32_result_is_finite": bool(torch.isfinite(q32).all())}

    losses = {}
    for label, per_sample in (("authors", False), ("per_sample", True)):
        c = small_config("cmoe")
        model = hashed.fill_module(cmoe_twin.ActorCritic(c))
        torch.manual_seed(11)
        obs = torch.randn(6, model.L["actor"][-1]["offset"] + model.L["actor"][-1]["size"])
        model.zero_grad()
        loss, gate = cmoe_twin.contrastive_loss(model, obs, per_sample=per_sample)
        loss.backward()
        grads = {k: t(p.grad) for k, p in model.named_parameters() if p.grad is not None}
        losses[label] = {"config": c, "actor_obs": t(obs), "loss": float(loss), "d_gate": t(gate.grad),
                         "normalized_prototypes": t(model.prototypes.weight), "grads": grads}
    g["loss"] = losses

    with open(out, "w") as f:
        json.dump(g, f, separators=(",", ":"))
        f.write("\n")
    print("wrote contrastive.json")


if __name__ == "__main__":
    main()
