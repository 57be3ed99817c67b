#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Fits a cmoe model's policy to imitation labels offline (behaviour cloning, or one round of
DAgger with its data set aggregated), with the PyTorch twin of the networks.

Reads the model file (kind cmoe_actor_critic: a model.cmoe or a checkpoint's network) and one or
more label dumps of `cmoe_reward_probe --dump-labels` (the expert's own states, or with
`--policy MODEL` the states a policy visits, labelled), fits the action mean (the experts'
actors and the gate, or Base's actor; the estimators stay as they are, their latents at the
mean, as the policy runs) to the labels by mse with Adam and a cosine learning rate, and writes
the model with the fitted policy, for cmoe_benchmark, cmoe_reward_probe --policy or the next
round. A tenth of the episodes (drawn by --seed) is held out.

  /usr/bin/python3 tools/fit_policy.py MODEL DUMP[,DUMP...] OUT [--epochs N] [--batch B] [--lr X] [--seed S]
                                        [--drop-before-fall N [--steps T]] [--ignore-last-action]
                                        [--contrastive W]

--contrastive W (CMoE models only) adds W times CMoE's contrastive loss to every minibatch's mse:
the authors' SwAV-style loss between the gate's and the terrain's projections (cmoe_twin's
contrastive_loss, which the C++ update matches: tests/contrastive), so that the gate, both
projectors and the prototypes are trained by it as in the CMoE update, where its weight is 1.
0, the default: the mse alone (the gate trained only through the actions). The fit then also
prints each epoch's mean contrastive loss.

--drop-before-fall N leaves out of the fit (and of the held-out error) the last N records of
every episode that ended in a fall, before the probe's time limit of T steps (`--steps`,
default 500): the states from which the expert itself fell, whose labels do not walk.

--ignore-last-action keeps the fitted networks (the actors and the gate) blind to the last
action of the current frame: their first layers' weights on those entries are zero at the start
and after every step. Labels that change little from one step to the next are fitted well by
copying the last action, which does not walk once the policy drives (behaviour cloning's
copycat problem); the history still reaches them through the state estimator's latent.

DAgger, one round: cmoe_reward_probe --policy M_k --dump-labels D_k, then
fit_policy.py M_k D_0,...,D_k M_{k+1} (docs/results.md). Prints the training and held-out mse
at the start and after every epoch; exit status 0 when the fit lowered the training mse,
1 when it did not or an input is refused, 77 without torch.
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "python"))

from fit_labels import before_fall, load  # noqa: E402


def blas_library(maps="/proc/self/maps"):
    """The BLAS this process has loaded (maps: its memory map), as the file's folder and name, or
    None (Debian: blas/ the reference BLAS, openblas-pthread/ or openblas-serial/ OpenBLAS).

    Debian's PyTorch does its matrix products through libblas.so.3, which is the reference BLAS
    unless an optimised one (OpenBLAS, BLIS, MKL) is installed as the alternative; the fits are
    about four times faster with OpenBLAS, and their last bits depend on which one it is."""
    try:
        with open(maps) as f:
            found = sorted({line.split()[-1] for line in f if len(line.split()) >= 6})
    except OSError:
        return None
    for prefix in ("libblas.so", "libopenblas", "libblis", "libmkl_rt"):
        for path in found:
            if os.path.basename(path).startswith(prefix):
                return os.path.join(os.path.basename(os.path.dirname(path)), os.path.basename(path))
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("dumps", help="label dumps, separated by commas")
    ap.add_argument("out")
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--drop-before-fall", type=int, default=0)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--ignore-last-action", action="store_true")
    ap.add_argument("--contrastive", type=float, default=0.0)
    a = ap.parse_args()
    if not (a.epochs >= 1 and a.batch >= 1 and np.isfinite(a.lr) and a.lr > 0 and a.drop_before_fall >= 0 and a.steps >= 1):
        sys.exit("--epochs, --batch, --steps: >= 1; --lr: > 0; --drop-before-fall: >= 0")
    if not (np.isfinite(a.contrastive) and a.contrastive >= 0):
        sys.exit("--contrastive: a finite weight >= 0")
    if a.contrastive > 0 and a.batch < 2:
        sys.exit("--contrastive: needs --batch >= 2 (Sinkhorn-Knopp balances the prototypes over the minibatch)")
    try:
        import torch
    except ImportError:
        print("fit_policy.py: torch is not importable (python3-torch)")
        sys.exit(77)
    import cmoe_file
    import cmoe_twin

    blas = blas_library()
    print(f"BLAS: {blas or 'not found'}")
    if blas is not None and blas.startswith("blas/"):
        print("fit_policy.py: PyTorch runs on the reference BLAS; with OpenBLAS (apt-get install libopenblas0) "
              "the fit is about four times faster", file=sys.stderr)

    try:
        kind, config, meta, tensors = cmoe_file.read_model(a.model)
    except (OSError, ValueError, KeyError) as e:
        sys.exit(f"{a.model}: {e}")
    if kind != "cmoe_actor_critic":
        sys.exit(f"{a.model}: a model of kind {kind}, not cmoe_actor_critic")
    model = cmoe_twin.ActorCritic(config)
    sd = model.state_dict()
    missing = [k for k in sd if k not in tensors]
    if missing or any(tensors[k].shape != sd[k].shape for k in sd):
        sys.exit(f"{a.model}: the tensors do not match the config's network (missing: {missing[:3]})")
    model.load_state_dict({k: tensors[k] for k in sd})
    if a.contrastive > 0 and model.variant != "cmoe":
        sys.exit(f"--contrastive: {a.model} is a {model.variant} model; the contrastive loss is CMoE's")

    xs, ys, es, first, dropped = [], [], [], 0, 0
    for path in a.dumps.split(","):
        x, y, e = load(path)
        if x.shape[1] != model.L["actor"][-1]["offset"] + model.L["actor"][-1]["size"] or y.shape[1] != model.config["observation"]["n_actions"]:
            sys.exit(f"{path}: observations of {x.shape[1]} and labels of {y.shape[1]} do not fit {a.model}")
        e = e - e.min() + first  # (numbered before any are left out: the same episodes held out)
        first = e.max() + 1
        keep = ~before_fall(e, a.steps, a.drop_before_fall)
        dropped += int((~keep).sum())
        xs.append(x[keep])
        ys.append(y[keep])
        es.append(e[keep])
    x, y, e = np.concatenate(xs), np.concatenate(ys), np.concatenate(es)
    torch.manual_seed(a.seed)
    held_episode = np.random.default_rng(a.seed).random(first) < 0.1
    train = ~held_episode[e]
    if train.sum() == 0 or (~train).sum() == 0:
        sys.exit("too few episodes to hold a tenth out")
    X, Y, tr = torch.tensor(x), torch.tensor(y), torch.tensor(train)
    Xt, Yt, Xv, Yv = X[tr], Y[tr], X[~tr], Y[~tr]

    nets = [model.actor] if model.variant == "base" else [model.gating_network] + [ex.actor for ex in model.experts]
    params = [p for net in nets for p in net.parameters()]
    if a.contrastive > 0:  # (the projectors and the prototypes: trained by the contrastive loss alone)
        params += [p for net in (model.gate_projector, model.terrain_projector, model.prototypes) for p in net.parameters()]
    blind = []  # (first-layer weight, columns) kept at zero
    if a.ignore_last_action:
        last = [t for t in model.L["frame"] if t["name"] == "last_action"]
        if not last:
            sys.exit(f"{a.model}: its frame has no last_action entry")
        cols = slice(last[0]["offset"], last[0]["offset"] + last[0]["size"])  # (the policy input starts with the frame)
        for net in nets:
            layer = next(m for m in net.modules() if isinstance(m, torch.nn.Linear))
            blind.append((layer.weight, cols))

    def blind_out():
        with torch.no_grad():
            for w, cols in blind:
                w[:, cols] = 0

    blind_out()
    opt = torch.optim.Adam(params, a.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, a.epochs)

    def errors():
        with torch.no_grad():
            sub = slice(0, min(len(Xt), 20000))
            return (float(((model.act_mean(Xt[sub])[0] - Yt[sub]) ** 2).mean()),
                    float(((model.act_mean(Xv)[0] - Yv) ** 2).mean()))

    t0, v0 = errors()
    print(f"{len(X)} samples of {first} episodes ({int(train.sum())} for fitting), label variance {float(Y.var(0).mean()):.4f}")
    if a.drop_before_fall:
        print(f"left out: {dropped} records, the last {a.drop_before_fall} of the episodes that ended in a fall before {a.steps} steps")
    print(f"start: training mse {t0:.4f}, held out {v0:.4f}", flush=True)
    t = t0
    for ep in range(a.epochs):
        perm = torch.randperm(len(Xt))
        c_sum, c_n = 0.0, 0
        for i in range(0, len(Xt), a.batch):
            b = perm[i:i + a.batch]
            xb = model.policy_input(Xt[b])
            loss = ((model.act_from_input(xb)[0] - Yt[b]) ** 2).mean()
            if a.contrastive > 0 and len(b) >= 2:
                c_loss, _ = cmoe_twin.contrastive_loss(model, Xt[b], x=xb)
                loss = loss + a.contrastive * c_loss
                c_sum += float(c_loss)
                c_n += 1
            opt.zero_grad()
            loss.backward()
            opt.step()
            blind_out()
        sched.step()
        t, v = errors()
        extra = f", contrastive {c_sum / max(1, c_n):.4f}" if a.contrastive > 0 else ""
        print(f"epoch {ep + 1}: training mse {t:.4f}, held out {v:.4f}{extra}", flush=True)
    meta = dict(meta or {})
    meta["fitted_by"] = "tools/fit_policy.py"
    meta["fitted_on"] = [os.path.basename(p) for p in a.dumps.split(",")]
    if a.ignore_last_action:
        meta["fitted_ignoring_last_action"] = True
    if a.contrastive > 0:
        meta["fitted_contrastive_weight"] = a.contrastive
    cmoe_file.write_model(a.out, kind, config, model.state_dict(), meta)
    print(f"wrote {a.out}")
    return 0 if t < t0 else 1


if __name__ == "__main__":
    sys.exit(main())
