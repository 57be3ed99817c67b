#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""How much of the imitation labels a policy could learn from what it observes.

Reads the file `cmoe_reward_probe --dump-labels FILE` writes (the `expert` row's actor
observations and labels, one record per policy step) and reports:

  - the labels' variance per joint and on average (action units);
  - their step-to-step jumps: within an episode the second difference of a smooth signal is
    small, and for a white part of variance s2 it has variance 6 s2, so var(second
    difference) / 6 bounds the part that moves independently from one step to the next;
  - the validation error of MLPs fitted to the labels from (a) the newest frame and the
    heights (what the CMoE actor reads directly, besides its estimators' latents) and (b) the
    whole observation (the ten frames of history and the heights), and (c) with a
    `--dump-hidden` dump, the whole observation and the state it does not carry (the feet's
    contacts, the support, the tipping and its rate, the zero-moment point outside the support,
    the base's linear velocity, the mass, the episode's gain factors, the double-support blend,
    the feet's pins, the yaw from the expert's heading). Episodes are split, the last fifth
    of them held out.

  /usr/bin/python3 tools/fit_labels.py FILE [--epochs N] [--inputs frame,full[,hidden]] [--seed S]
                                       [--hidden-columns a,b-c] [--before-fall N [--steps T]]

--hidden-columns picks the hidden columns the hidden fit adds (the probe's order: contacts 0-1,
support 2-3, tipping 4-7, zero-moment point 8-9, base velocity 10-12, mass and gains 13-15,
blend weight 16, pin ages 17-18, soles' tilts 19-22, yaw from the expert's heading 23);
--before-fall N reports the held-out error apart for the last N records of the episodes that
ended in a fall (shorter than the probe's --steps T, default 500) and for the rest.
  /usr/bin/python3 tools/fit_labels.py FILE --falls [--steps T]
counts, instead of fitting, how the episodes that ended in a fall ended: tipped (the tipping
displacement over 0.1 m at the last record) forward, back or sideways, or not tipped, and
whether in double support (fall_kinds); and how often an ankle pitch is at its lower limit in the
falls' last 20 records and in the others (the G1's, read from the observation).
  /usr/bin/python3 tools/fit_labels.py --check   (the white-part estimate on a known signal)
"""
import argparse
import sys

import numpy as np


def load(path, with_hidden=False):
    """(observations, labels, episode) of a dump; with_hidden: and the harness's hidden state
    (`--dump-hidden`, header CMOELBL2; no columns for a CMOELBL1 dump)."""
    with open(path, "rb") as f:
        head = f.read(8)
        if head not in (b"CMOELBL1", b"CMOELBL2"):
            sys.exit(f"{path}: not a label dump (cmoe_reward_probe --dump-labels)")
        n_sizes = 2 if head == b"CMOELBL1" else 3
        sizes = f.read(4 * n_sizes)
        if len(sizes) < 4 * n_sizes:
            sys.exit(f"{path}: truncated header")
        sizes = np.frombuffer(sizes, dtype=np.int32)
        n_obs, n_act = int(sizes[0]), int(sizes[1])
        n_hidden = int(sizes[2]) if n_sizes == 3 else 0
        if not (0 < n_obs < 1 << 20 and 0 < n_act < 1 << 12 and 0 <= n_hidden < 1 << 12):
            sys.exit(f"{path}: sizes out of range ({n_obs}, {n_act}, {n_hidden})")
        data = np.frombuffer(f.read(), dtype=np.float32)
    rec = n_obs + n_hidden + n_act + 1
    if data.size == 0 or data.size % rec:
        sys.exit(f"{path}: truncated ({data.size} floats, records of {rec})")
    d = data.reshape(-1, rec)
    if not np.isfinite(d).all():
        sys.exit(f"{path}: non-finite values")
    obs, hidden = d[:, :n_obs], d[:, n_obs:n_obs + n_hidden]
    labels, episode = d[:, n_obs + n_hidden:n_obs + n_hidden + n_act], d[:, -1].astype(np.int64)
    return (obs, labels, episode, hidden) if with_hidden else (obs, labels, episode)


def before_fall(episode, steps, n):
    """Mask of the records among the last n of every episode with fewer than `steps` records:
    the probe's episodes end at its time limit (`--steps`) or by a termination, so the shorter
    ones ended in a fall, and their last records are the states from which the expert fell."""
    mask = np.zeros(len(episode), dtype=bool)
    if n <= 0:
        return mask
    for e in np.unique(episode):
        idx = np.flatnonzero(episode == e)
        if len(idx) < steps:
            mask[idx[-n:]] = True
    return mask


def fall_kinds(episode, hidden, steps, tipped=0.1, last=20):
    """How the episodes with fewer than `steps` records ended, from a `--dump-hidden` dump's
    columns at their last records: {kind: count}. A kind is "tipped forward", "tipped back" or
    "tipped sideways" where the tipping displacement (columns 4-5, world xy, the runway along
    x) is over `tipped` m at the last record, by its larger component, else "not tipped"; and
    " in double support" where column 2 is set in over 80 % of the last `last` records."""
    kinds = {}
    for e in np.unique(episode):
        idx = np.flatnonzero(episode == e)
        if len(idx) >= steps:
            continue
        dx, dy = hidden[idx[-1], 4], hidden[idx[-1], 5]
        if np.hypot(dx, dy) <= tipped:
            k = "not tipped"
        elif abs(dy) >= abs(dx):
            k = "tipped sideways"
        else:
            k = "tipped forward" if dx > 0 else "tipped back"
        if hidden[idx[-last:], 2].mean() > 0.8:
            k += " in double support"
        kinds[k] = kinds.get(k, 0) + 1
    return kinds


# the G1's ankle pitch joints in the actor observation's newest frame: dof_pos (q - q0, x 1) starts
# at column 9 (after the command, the angular velocity and the gravity), the ankle pitches are
# joints 4 and 10 (robot/description.hpp: q0 -0.2 rad, the lower limit -0.873 rad)
ANKLE_PITCH_COLUMNS = (9 + 4, 9 + 10)
ANKLE_PITCH_Q0, ANKLE_PITCH_LOWER = -0.2, -0.873


def ankle_at_limit(obs, tol=0.03):
    """Per record: an ankle pitch within `tol` rad of its lower limit (the observed angle, noise
    included)."""
    q = obs[:, list(ANKLE_PITCH_COLUMNS)] + ANKLE_PITCH_Q0
    return (q <= ANKLE_PITCH_LOWER + tol).any(1)


def limit_share(episode, at_limit, steps, last=20):
    """(share of the falls' last `last` records with an ankle at its limit, share of all the
    other records)."""
    near = before_fall(episode, steps, last)
    return (at_limit[near].mean() if near.any() else float("nan"),
            at_limit[~near].mean() if (~near).any() else float("nan"))


def white_part(labels, episode):
    parts = []
    for e in np.unique(episode):
        y = labels[episode == e]
        if len(y) >= 3:
            parts.append(y[2:] - 2 * y[1:-1] + y[:-2])
    d2 = np.concatenate(parts)
    return d2.var(0) / 6


def fit(x, y, train, epochs, seed):
    try:
        import torch
    except ImportError:
        print("fit_labels.py: torch is not importable (python3-torch); the fits are skipped")
        sys.exit(77)
    torch.manual_seed(seed)
    X = torch.tensor(x)
    Y = torch.tensor(y)
    mu, sd = X[train].mean(0), X[train].std(0) + 1e-3
    X = (X - mu) / sd
    net = torch.nn.Sequential(torch.nn.Linear(X.shape[1], 256), torch.nn.ELU(), torch.nn.Linear(256, 128),
                              torch.nn.ELU(), torch.nn.Linear(128, Y.shape[1]))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    tr = torch.tensor(train)
    Xt, Yt, Xv, Yv = X[tr], Y[tr], X[~tr], Y[~tr]
    for _ in range(epochs):
        perm = torch.randperm(len(Xt))
        for i in range(0, len(Xt), 512):
            b = perm[i:i + 512]
            loss = ((net(Xt[b]) - Yt[b]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        sq_held = ((net(Xv) - Yv) ** 2).mean(1).numpy()
        return float(((net(Xt) - Yt) ** 2).mean()), float(sq_held.mean()), sq_held


def check():
    # a smooth walk-like signal (50 Hz, 1.3 Hz) plus white noise of variance 0.04, in 8 episodes
    rng = np.random.default_rng(1)
    t = np.arange(8 * 400) / 50.0
    episode = np.repeat(np.arange(8), 400)
    smooth = np.stack([np.sin(2 * np.pi * 1.3 * t + k) for k in range(3)], 1)
    est = white_part(smooth + rng.normal(0, 0.2, smooth.shape), episode)
    ok = np.all(np.abs(est - 0.04) < 0.004) and np.all(white_part(smooth, episode) < 1e-3)
    print(f"white part of N(0, 0.2^2) on a smooth signal: {est.round(4)} (0.04 expected): {'ok' if ok else 'FAILED'}")
    # the ankle-limit shares by hand: an episode of 3 records (a fall with --steps 4) and one of 4
    # (to the end); observed ankle pitches (q - q0) -0.2 (q -0.4), -0.66 (0.013 rad from the
    # limit), -0.70 (past it, the other ankle), 0; the falls' last 2 records are the records 1, 2
    obs = np.zeros((7, 20), np.float32)
    obs[:, ANKLE_PITCH_COLUMNS[1]] = [-0.2, -0.66, -0.2, 0.0, -0.66, 0.0, 0.0]
    obs[2, ANKLE_PITCH_COLUMNS[0]] = -0.70
    at = ankle_at_limit(obs)
    shares = limit_share(np.array([0, 0, 0, 1, 1, 1, 1]), at, 4, last=2)
    ok2 = list(at) == [False, True, True, False, True, False, False] and np.allclose(shares, (1.0, 0.2))
    print(f"ankle at its limit, by hand: {list(map(int, at))}, shares {shares}: {'ok' if ok2 else 'FAILED'}")
    return 0 if ok and ok2 else 1


def main():
    if sys.argv[1:] == ["--check"]:
        sys.exit(check())
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file")
    ap.add_argument("--epochs", type=int, default=15)
    ap.add_argument("--inputs", default="frame,full")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frame", type=int, default=45, help="frame size (the newest frame leads the observation)")
    ap.add_argument("--heights", type=int, default=77, help="heights at the observation's end")
    ap.add_argument("--hidden-columns", default="", help="the hidden columns the hidden fit adds (a,b-c; all by default)")
    ap.add_argument("--before-fall", type=int, default=0,
                    help="also the held-out error apart for the last N records of the episodes that ended in a fall")
    ap.add_argument("--steps", type=int, default=500, help="the probe's time limit (--steps), for --before-fall and --falls")
    ap.add_argument("--falls", action="store_true", help="only how the episodes that ended in a fall ended (a --dump-hidden dump)")
    a = ap.parse_args()
    obs, labels, episode, hidden = load(a.file, with_hidden=True)
    if a.falls:
        if hidden.shape[1] < 24:
            sys.exit("--falls: needs a --dump-hidden dump")
        kinds = fall_kinds(episode, hidden, a.steps)
        n = sum(kinds.values())
        print(f"{n} of {len(np.unique(episode))} episodes ended before {a.steps} steps:")
        for k, c in sorted(kinds.items(), key=lambda kc: -kc[1]):
            print(f"  {c:5d}  {k}")
        falls, rest = limit_share(episode, ankle_at_limit(obs), a.steps)
        print(f"an ankle pitch within 0.03 rad of its lower limit: {100 * falls:.1f} % of the falls' last 20 records, "
              f"{100 * rest:.1f} % of the other records")
        return
    episodes = np.unique(episode)
    held = episodes[int(0.8 * len(episodes)):]
    train = ~np.isin(episode, held)
    var = labels.var(0)
    wp = white_part(labels, episode)
    print(f"{len(labels)} steps of {len(episodes)} episodes ({train.sum()} for fitting, {(~train).sum()} held out)")
    print("label variance per joint:  " + " ".join(f"{v:.3f}" for v in var) + f"   mean {var.mean():.4f}")
    print("white part, var(d2)/6:     " + " ".join(f"{v:.3f}" for v in wp) + f"   mean {wp.mean():.4f}")
    if len(held) == 0 or train.sum() == 0:
        sys.exit("too few episodes to hold some out")
    inputs = {"frame": ("the newest frame and the heights", np.concatenate([obs[:, :a.frame], obs[:, -a.heights:]], 1)),
              "full": ("the whole observation", obs)}
    if hidden.shape[1]:
        cols = list(range(hidden.shape[1]))
        if a.hidden_columns:
            try:
                cols = [c for part in a.hidden_columns.split(",")
                        for c in (range(int(part.split("-")[0]), int(part.split("-")[1]) + 1) if "-" in part else [int(part)])]
            except ValueError:
                sys.exit(f"--hidden-columns: not a list of columns and ranges: '{a.hidden_columns}'")
            if not cols or any(c < 0 or c >= hidden.shape[1] for c in cols):
                sys.exit(f"--hidden-columns: columns in [0, {hidden.shape[1] - 1}]")
        inputs["hidden"] = ("the whole observation and the hidden state", np.concatenate([obs, hidden[:, cols]], 1))
    near = before_fall(episode, a.steps, a.before_fall)[~train]
    for key in a.inputs.split(","):
        if key not in inputs:
            sys.exit(f"--inputs: unknown '{key}' (frame, full; hidden with a --dump-hidden dump)")
        name, x = inputs[key]
        t, v, sq = fit(x, labels, train, a.epochs, a.seed)
        print(f"MLP 256-128 on {name} ({x.shape[1]}), {a.epochs} epochs: training mse {t:.4f}, held out {v:.4f}"
              f" ({v / var.mean():.2f} of the variance)")
        if a.before_fall > 0:
            print(f"  held out, the last {a.before_fall} records before a fall ({near.mean():.3f} of them): "
                  f"{sq[near].mean() if near.any() else float('nan'):.4f}; the rest: {sq[~near].mean():.4f}")


if __name__ == "__main__":
    main()
