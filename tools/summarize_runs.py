#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""The paper-style comparison of trained variants from their runs' analyses.

    /usr/bin/python3 tools/summarize_runs.py ROOT [--out DIR] [--no-plots]

ROOT holds one directory per variant (base, vanilla_moe, cmoe), each with one directory per
seed holding cmoe_train's log.csv and cmoe_analyze's analysis.json (what tools/reproduce.sh
lays out). Writes DIR/summary.md and DIR/summary.json (DIR defaults to ROOT), and with
matplotlib DIR/training_by_variant.png (the seeds' mean reward and terrain level, their range
shaded).

Per terrain and variant: the success rate over every robot of every seed with its 95 % Wilson
interval, the seeds' own success rates (their spread is the training's variance), and the mean
travel distance with the seeds' standard deviation. Per mixture variant: the specialisation
metrics of the gates by terrain (silhouette, NMI, mean Jensen-Shannon divergence, mean entropy
of the samples' activations / ln N), mean and standard deviation over seeds.
"""

import argparse
import csv
import json
import math
import os
import sys

VARIANTS = ("base", "vanilla_moe", "cmoe")
LABELS = {"base": "Base", "vanilla_moe": "Vanilla MoE", "cmoe": "CMoE"}
METRICS = ("silhouette", "nmi", "mean_js", "mean_entropy")


class InputError(Exception):
    pass


def wilson(successes, n, z=1.959963984540054):
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def mean_sd(xs):
    if not xs:
        return (float("nan"), float("nan"))
    m = sum(xs) / len(xs)
    if len(xs) < 2:
        return (m, float("nan"))
    return (m, math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)))


def load_runs(root):
    runs = {}
    for v in VARIANTS:
        d = os.path.join(root, v)
        if not os.path.isdir(d):
            continue
        for seed in sorted(os.listdir(d)):
            path = os.path.join(d, seed, "analysis.json")
            if not os.path.exists(path):
                continue
            try:
                with open(path) as f:
                    a = json.load(f)
            except ValueError as e:
                raise InputError("%s: %s" % (path, e))
            if "benchmark" not in a or "terrains" not in a["benchmark"]:
                raise InputError("%s: no benchmark report (cmoe_analyze's analysis.json?)" % path)
            log = os.path.join(d, seed, "log.csv")
            runs.setdefault(v, []).append({"seed": seed, "analysis": a, "log": log if os.path.exists(log) else None})
    if not runs:
        raise InputError("%s: no VARIANT/SEED/analysis.json below it" % root)
    return runs


def summarize(runs):
    terrains = []
    for rs in runs.values():
        for t in rs[0]["analysis"]["benchmark"]["terrains"]:
            if t["terrain"] not in terrains:
                terrains.append(t["terrain"])
    table = {}
    for v, rs in runs.items():
        for name in terrains:
            succ = n = 0
            rates, dists = [], []
            for r in rs:
                for t in r["analysis"]["benchmark"]["terrains"]:
                    if t["terrain"] != name:
                        continue
                    succ += int(t["successes"])
                    n += int(t["robots"])
                    rates.append(float(t["success_rate"]))
                    dists.append(float(t["mean_distance"]))
            if n == 0:
                continue
            lo, hi = wilson(succ, n)
            d_mean, d_sd = mean_sd(dists)
            table.setdefault(name, {})[v] = {
                "success_rate": succ / n, "ci95": [lo, hi], "robots": n, "seed_rates": rates,
                "distance_mean": d_mean, "distance_sd_seeds": d_sd}
    spec = {}
    for v, rs in runs.items():
        if v == "base":  # one expert: no gate to specialise
            continue
        vals = {m: [] for m in METRICS}
        for r in rs:
            s = r["analysis"].get("terrains")
            if not isinstance(s, dict):
                continue
            for m in METRICS:
                if isinstance(s.get(m), (int, float)):
                    vals[m].append(float(s[m]))
        if any(vals.values()):
            spec[v] = {m: {"mean": mean_sd(x)[0], "sd": mean_sd(x)[1], "seeds": x} for m, x in vals.items()}
    return terrains, table, spec


def fmt(x, digits=2):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else ("%.*f" % (digits, x))


def markdown(runs, terrains, table, spec):
    vs = [v for v in VARIANTS if v in runs]
    out = []
    seeds = ", ".join("%s: %d" % (LABELS[v], len(runs[v])) for v in vs)
    out.append("Seeds per variant: %s.\n" % seeds)

    def terrain_table(title, cell):  # one row per terrain, one column per variant
        out.append(title)
        out.append("| terrain | " + " | ".join(LABELS[v] for v in vs) + " |")
        out.append("|---" * (len(vs) + 1) + "|")
        for name in terrains:
            cs = [table.get(name, {}).get(v) for v in vs]
            out.append("| %s | %s |" % (name, " | ".join("–" if c is None else cell(c) for c in cs)))

    terrain_table("Success rate over all robots of all seeds [95 % Wilson interval] (the seeds' own rates):\n",
                  lambda c: "%.0f %% [%.0f, %.0f] (%s)" % (100 * c["success_rate"], 100 * c["ci95"][0], 100 * c["ci95"][1],
                                                         " / ".join("%.0f" % (100 * r) for r in c["seed_rates"])))
    terrain_table("\nMean travel distance (m) ± the seeds' standard deviation:\n",
                  lambda c: "%s ± %s" % (fmt(c["distance_mean"]), fmt(c["distance_sd_seeds"])))
    if spec:
        out.append("\nGate specialisation by terrain (mean ± sd over seeds):\n")
        out.append("| variant | silhouette | NMI | mean JS (bits) | mean entropy / ln N |")
        out.append("|---|---|---|---|---|")
        for v in vs:
            if v not in spec:
                continue
            s = spec[v]
            out.append("| %s | %s |" % (LABELS[v], " | ".join("%s ± %s" % (fmt(s[m]["mean"], 3), fmt(s[m]["sd"], 3)) for m in METRICS)))
    return "\n".join(out) + "\n"


def read_log(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for col in ("iteration", "mean_reward", "terrain_level"):
        if not rows or col not in rows[0]:
            raise InputError("%s: needs the column %s" % (path, col))
    try:
        return ([float(r["iteration"]) for r in rows], [float(r["mean_reward"]) for r in rows],
                [float(r["terrain_level"]) for r in rows])
    except ValueError:
        raise InputError("%s: not a number" % path)


def plot_training(runs, out):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for v in VARIANTS:
        logs = [read_log(r["log"]) for r in runs.get(v, []) if r["log"]]
        if not logs:
            continue
        n = min(len(l[0]) for l in logs)
        it = logs[0][0][:n]
        for ax, k in zip(axes, (1, 2)):
            ys = [l[k][:n] for l in logs]
            # a 10-iteration running mean keeps the curves readable
            sm = [[sum(y[max(0, i - 9):i + 1]) / len(y[max(0, i - 9):i + 1]) for i in range(n)] for y in ys]
            mean = [sum(c) / len(c) for c in zip(*sm)]
            ax.plot(it, mean, lw=1.2, label="%s (%d seeds)" % (LABELS[v], len(logs)))
            ax.fill_between(it, [min(c) for c in zip(*sm)], [max(c) for c in zip(*sm)], alpha=0.2)
    axes[0].set_xlabel("iteration")
    axes[0].set_ylabel("mean reward per step")
    axes[1].set_xlabel("iteration")
    axes[1].set_ylabel("mean terrain level")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "training_by_variant.png"), dpi=120)
    plt.close(fig)
    return True


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root")
    p.add_argument("--out")
    p.add_argument("--no-plots", action="store_true")
    a = p.parse_args(argv)
    out = a.out or a.root
    try:
        runs = load_runs(a.root)
        terrains, table, spec = summarize(runs)
        os.makedirs(out, exist_ok=True)
        md = markdown(runs, terrains, table, spec)
        with open(os.path.join(out, "summary.md"), "w") as f:
            f.write(md)
        with open(os.path.join(out, "summary.json"), "w") as f:
            json.dump({"terrains": table, "specialisation": spec,
                       "seeds": {v: [r["seed"] for r in rs] for v, rs in runs.items()}}, f, indent=1)
        plotted = False if a.no_plots else plot_training(runs, out)
    except InputError as e:
        print("summarize_runs.py: %s" % e, file=sys.stderr)
        return 1
    sys.stdout.write(md)
    print("wrote %s%s" % (os.path.join(out, "summary.md"), ", training_by_variant.png" if plotted else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
