#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""PyTorch peer of bench_contrastive: the authors' Sinkhorn-Knopp and contrastive loss at the
official minibatch (B = 24576, K = 32), forward and forward + backward, on one thread.
Prints one JSON object with per-call times in milliseconds (median, p99, max)."""
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools", "python"))

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

import cmoe_twin  # noqa: E402


def timed(fn, reps):
    for _ in range(3):
        fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1e3)
    ts.sort()
    return {"median_ms": statistics.median(ts), "p99_ms": ts[min(len(ts) - 1, int(0.99 * (len(ts) - 1) + 0.5))],
            "max_ms": ts[-1], "reps": reps}


def main():
    threads = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 30
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    B, K = 24576, 32
    act = "elu"
    gate_proj = cmoe_twin.mlp([5, 128, 64, 16], act)
    terr_proj = cmoe_twin.mlp([93, 128, 64, 16], act)
    protos = torch.nn.Embedding(K, 16)
    w = torch.softmax(torch.randn(B, 5), dim=1).requires_grad_(True)
    h = torch.randn(B, 93)
    scores = F.normalize(torch.randn(B, 16), dim=-1) @ F.normalize(torch.randn(K, 16), dim=-1).T

    def loss_fn():
        gz = F.normalize(gate_proj(w), dim=-1, p=2)
        hz = F.normalize(terr_proj(h), dim=-1, p=2)
        with torch.no_grad():
            protos.weight.copy_(F.normalize(protos.weight.data.clone(), dim=-1, p=2))
        s_g = gz @ protos.weight.T
        s_e = hz @ protos.weight.T
        with torch.no_grad():
            q_g = cmoe_twin.sinkhorn(s_g)
            q_e = cmoe_twin.sinkhorn(s_e)
        lp_g = F.log_softmax(s_g / 0.2, dim=-1)
        lp_e = F.log_softmax(s_e / 0.2, dim=-1)
        return -0.5 * (q_g * lp_e + q_e * lp_g).mean()

    def fwd():
        with torch.no_grad():
            loss_fn()

    def fwd_bwd():
        for p in list(gate_proj.parameters()) + list(terr_proj.parameters()) + [protos.weight, w]:
            p.grad = None
        loss_fn().backward()

    out = {"peer": "PyTorch %s" % torch.__version__, "threads": threads,
           "sinkhorn": timed(lambda: cmoe_twin.sinkhorn(scores), reps),
           "loss_forward": timed(fwd, reps),
           "loss_forward_backward": timed(fwd_bwd, reps)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
