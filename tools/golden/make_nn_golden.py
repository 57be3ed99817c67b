#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Generates tests/golden/nn.json: reference values for cmoe's nn/ from PyTorch.

Run with Debian's interpreter, which sees python3-torch:

    /usr/bin/python3 tools/golden/make_nn_golden.py [output.json]

Every forward value comes from torch's own modules and functions; every gradient from autograd.
Tensors are written as {"shape": [...], "data": [...]} with data in row-major (torch) order.
A batch tensor of shape (B, n) here is the (n x B) column-major matrix of the C++ side.
"""
import json
import math
import os
import sys

import torch

torch.manual_seed(20261213)
DT = torch.float32


def t(x):
    x = x.detach().to(torch.float64).contiguous()
    return {"shape": list(x.shape), "data": [float(v) for v in x.flatten().tolist()]}


def rnd(*shape, scale=1.0):
    return (torch.randn(*shape, dtype=DT) * scale)


def make_seq(dims, hidden, output):
    layers = []
    for k in range(len(dims) - 1):
        layers.append(torch.nn.Linear(dims[k], dims[k + 1]))
        act = output if k == len(dims) - 2 else hidden
        if act is not None:
            layers.append(act())
    return torch.nn.Sequential(*layers)


def mlp_case(dims, hidden, output, hidden_name, output_name, batch):
    net = make_seq(dims, hidden, output).to(DT)
    x = rnd(batch, dims[0], scale=1.5).requires_grad_(True)
    y = net(x)
    dy = rnd(*y.shape)
    (y * dy).sum().backward()
    case = {"dims": dims, "hidden_activation": hidden_name, "output_activation": output_name,
            "x": t(x), "y": t(y), "dy": t(dy), "dx": t(x.grad), "params": {}, "grads": {}}
    for name, p in net.state_dict().items():
        case["params"][name] = t(p)
    for name, p in net.named_parameters():
        case["grads"][name] = t(p.grad)
    return case


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(__file__), "..", "..", "tests", "golden", "nn.json")
    g = {"generator": "tools/golden/make_nn_golden.py", "torch_version": torch.__version__}

    # Linear: y = x W^T + b and its gradients
    lin = torch.nn.Linear(7, 5).to(DT)
    x = rnd(4, 7).requires_grad_(True)
    y = lin(x)
    dy = rnd(4, 5)
    (y * dy).sum().backward()
    g["linear"] = {"W": t(lin.weight), "b": t(lin.bias), "x": t(x), "y": t(y), "dy": t(dy),
                   "dW": t(lin.weight.grad), "db": t(lin.bias.grad), "dx": t(x.grad)}

    # MLPs as nn.Sequential, the authors' construction
    g["mlp_elu"] = mlp_case([9, 16, 8, 3], torch.nn.ELU, None, "elu", "identity", 5)
    g["mlp_elu_out"] = mlp_case([12, 10, 6], torch.nn.ELU, torch.nn.ELU, "elu", "elu", 3)
    g["mlp_relu_tanh"] = mlp_case([6, 10, 4], torch.nn.ReLU, torch.nn.Tanh, "relu", "tanh", 4)

    # activations on values spanning both signs and both tails
    z = torch.cat([torch.linspace(-12, 12, 49, dtype=DT), torch.tensor([-1e-6, 1e-6, -30.0, 30.0], dtype=DT)])
    acts = {}
    for name, fn in [("elu", torch.nn.functional.elu), ("relu", torch.relu), ("tanh", torch.tanh)]:
        zz = z.clone().requires_grad_(True)
        yy = fn(zz)
        dyy = torch.linspace(-2, 2, zz.numel(), dtype=DT)
        (yy * dyy).sum().backward()
        acts[name] = {"y": t(yy), "dy": t(dyy), "dz": t(zz.grad)}
    g["activations"] = {"z": t(z), **acts}

    # softmax / log_softmax per sample, with large logits
    x = rnd(4, 6, scale=3.0)
    x[1, 2] = 80.0
    x[2, :] = torch.tensor([100.0, 99.0, -100.0, 0.0, 50.0, 100.0])
    cases = {}
    for name, fn in [("softmax", torch.softmax), ("log_softmax", torch.log_softmax)]:
        xx = x.clone().requires_grad_(True)
        yy = fn(xx, dim=1)
        dyy = rnd(4, 6)
        (yy * dyy).sum().backward()
        cases[name] = {"y": t(yy), "dy": t(dyy), "dx": t(xx.grad)}
    g["softmax"] = {"x": t(x), **cases}

    # L2 normalisation, one column with a norm below eps
    x = rnd(5, 16)
    x[3] = x[3] * 1e-14
    xx = x.clone().requires_grad_(True)
    yy = torch.nn.functional.normalize(xx, dim=1)
    dyy = rnd(5, 16)
    (yy * dyy).sum().backward()
    g["l2_normalize"] = {"x": t(x), "y": t(yy), "dy": t(dyy), "dx": t(xx.grad)}

    # diagonal Gaussian as rsl_rl builds it: Normal(mean, mean*0 + std), sums over actions
    B, n = 6, 12
    mu = rnd(B, n).requires_grad_(True)
    std = (torch.rand(n, dtype=DT) * 1.5 + 0.2).requires_grad_(True)
    actions = (mu.detach() + rnd(B, n) * std.detach())
    dist = torch.distributions.Normal(mu, mu * 0.0 + std)
    logp = dist.log_prob(actions).sum(dim=-1)
    w = rnd(B)
    (logp * w).sum().backward()
    dmu, dstd = mu.grad.clone(), std.grad.clone()
    std2 = std.detach().clone().requires_grad_(True)
    ent = torch.distributions.Normal(mu.detach(), mu.detach() * 0.0 + std2).entropy().sum(dim=-1)
    v = rnd(B)
    (ent * v).sum().backward()
    mu_old = mu.detach() + rnd(B, n, scale=0.1)
    sigma_old = std.detach().expand(B, n) * (1.0 + 0.2 * torch.rand(B, n, dtype=DT))
    sigma = std.detach()
    kl = torch.sum(torch.log(sigma / sigma_old + 1.e-5)
                   + (torch.square(sigma_old) + torch.square(mu_old - mu.detach()))
                   / (2.0 * torch.square(sigma)) - 0.5, axis=-1)
    g["gaussian"] = {"mu": t(mu), "std": t(std), "actions": t(actions), "log_prob": t(logp),
                     "w": t(w), "dmu": t(dmu), "dstd": t(dstd), "entropy": t(ent), "v": t(v),
                     "dstd_entropy": t(std2.grad), "mu_old": t(mu_old),
                     "sigma_old": t(sigma_old), "kl": t(kl)}

    # Adam on a fixed least-squares problem: loss = mean((x W^T + b - target)^2)
    X = rnd(8, 4)
    T = rnd(8, 3)
    adam_cases = {}
    for label, opts in [("default", dict(lr=0.05)),
                        ("weight_decay", dict(lr=0.02, betas=(0.8, 0.99), eps=1e-6, weight_decay=0.1))]:
        torch.manual_seed(7)
        lin = torch.nn.Linear(4, 3).to(DT)
        opt = torch.optim.Adam(lin.parameters(), **opts)
        steps = [{"W": t(lin.weight), "b": t(lin.bias)}]
        for _ in range(6):
            opt.zero_grad()
            loss = torch.mean((lin(X) - T) ** 2)
            loss.backward()
            opt.step()
            steps.append({"W": t(lin.weight), "b": t(lin.bias), "loss": float(loss)})
        adam_cases[label] = {"options": {"lr": opts["lr"], "beta1": opts.get("betas", (0.9, 0.999))[0],
                                         "beta2": opts.get("betas", (0.9, 0.999))[1],
                                         "eps": opts.get("eps", 1e-8),
                                         "weight_decay": opts.get("weight_decay", 0.0)},
                             "steps": steps}
    g["adam"] = {"x": t(X), "target": t(T), **adam_cases}

    # global-norm clipping
    grads = [rnd(5, 3, scale=0.7), rnd(4), rnd(2, 2, scale=2.0)]
    params = [torch.zeros_like(a).requires_grad_(True) for a in grads]
    for p, a in zip(params, grads):
        p.grad = a.clone()
    total = torch.nn.utils.clip_grad_norm_(params, 1.0)
    g["clip_grad_norm"] = {"max_norm": 1.0, "before": [t(a) for a in grads],
                           "after": [t(p.grad) for p in params], "total_norm": float(total)}

    # rsl_rl's EmpiricalNormalization, written out with torch ops
    n = 5
    mean = torch.zeros(1, n)
    var = torch.ones(1, n)
    std = torch.ones(1, n)
    count = torch.tensor(0, dtype=torch.long)
    batches = [rnd(7, n, scale=2.0) + 3.0, rnd(3, n) - 1.0, rnd(11, n, scale=0.5)]
    for xb in batches:
        count_x = xb.shape[0]
        count += count_x
        rate = count_x / count
        var_x = torch.var(xb, dim=0, unbiased=False, keepdim=True)
        mean_x = torch.mean(xb, dim=0, keepdim=True)
        delta_mean = mean_x - mean
        mean += rate * delta_mean
        var += rate * (var_x - var + delta_mean * (mean_x - mean))
        std = torch.sqrt(var)
    xq = rnd(4, n)
    yq = (xq - mean) / (std + 1e-2)
    g["normalizer"] = {"eps": 1e-2, "batches": [t(b) for b in batches], "mean": t(mean[0]),
                       "var": t(var[0]), "std": t(std[0]), "count": int(count), "x": t(xq),
                       "y": t(yq)}

    with open(out_path, "w") as f:
        json.dump(g, f, indent=1)
        f.write("\n")
    print("wrote", os.path.normpath(out_path))


if __name__ == "__main__":
    main()
