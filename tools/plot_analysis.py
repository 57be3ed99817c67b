#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""The paper's analysis figures from cmoe_analyze's output (and a training log):

    /usr/bin/python3 tools/plot_analysis.py DIR [--out OUTDIR] [--training LOG.csv ...]
                                                [--robot R] [--tsne-samples N]

DIR holds gates_terrains.csv, gates_course.csv and analysis.json (cmoe_analyze --out DIR).
Writes into OUTDIR (default DIR), as PNG:
    course_activation.png   one robot's gate activations along the mixed course against time,
                            the segment under it shaded (the paper's expert-behaviour figure)
    gates_tsne.png          a t-SNE of the gate activations coloured by terrain (its t-SNE
                            figure; scikit-learn's TSNE on an even subsample)
    ablation.png            success rate per terrain with each expert removed (its ablation)
    training_curves.png     with --training: mean reward and terrain level against iteration,
                            one line per log (CSV with columns iteration, mean_reward,
                            terrain_level)
Needs Debian's python3-matplotlib and python3-sklearn. Exit status 0; 1 on a missing or
malformed input (the message names it); 77 when matplotlib or scikit-learn is missing.
"""
import argparse
import csv
import json
import os
import sys

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from sklearn.manifold import TSNE
except ImportError as e:  # pragma: no cover - depends on the machine
    print("plot_analysis.py: %s (install python3-matplotlib python3-sklearn)" % e, file=sys.stderr)
    sys.exit(77)


class InputError(Exception):
    pass


def read_gates(path):
    """(labels, robots, time, x, weights) of a gate-log CSV."""
    if not os.path.exists(path):
        raise InputError("%s: missing" % path)
    with open(path) as f:
        rows = list(csv.reader(f))
    if not rows or rows[0][:5] != ["label", "robot", "time", "x", "y"] or len(rows[0]) < 6:
        raise InputError("%s: not a gate log (header label,robot,time,x,y,w0,...)" % path)
    n = len(rows[0]) - 5
    labels, robots, time, x, w = [], [], [], [], []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != n + 5:
            raise InputError("%s:%d: %d fields, expected %d" % (path, i, len(r), n + 5))
        try:
            labels.append(r[0])
            robots.append(int(r[1]))
            time.append(float(r[2]))
            x.append(float(r[3]))
            w.append([float(v) for v in r[5:]])
        except ValueError:
            raise InputError("%s:%d: not a number" % (path, i))
    return labels, np.array(robots), np.array(time), np.array(x), np.array(w).reshape(-1, n)


def plot_course(path, out, robot, segment_names):
    labels, robots, time, x, w = read_gates(path)
    if len(labels) == 0:
        raise InputError("%s: no samples" % path)
    if robot not in set(robots.tolist()):
        robot = int(robots[0])
    pick = robots == robot
    t, wr, lab = time[pick], w[pick], [l for l, p in zip(labels, pick) if p]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    colours = plt.cm.Pastel1(np.linspace(0, 1, max(2, len(segment_names))))
    # the segment under the robot, shaded
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or lab[i] != lab[start]:
            k = segment_names.index(lab[start]) if lab[start] in segment_names else 0
            ax.axvspan(t[start], t[i - 1], color=colours[k], alpha=0.6, lw=0)
            ax.text(0.5 * (t[start] + t[i - 1]), 1.02, lab[start], ha="center", va="bottom", fontsize=8)
            start = i
    for e in range(w.shape[1]):
        ax.plot(t, wr[:, e], lw=1.2, label="expert %d" % e)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("gate activation")
    ax.set_ylim(0, 1.1)
    ax.set_title("robot %d along the mixed course" % robot, fontsize=10, pad=14)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=7, ncol=w.shape[1], frameon=False)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "course_activation.png"), dpi=120)
    plt.close(fig)


def plot_tsne(path, out, samples):
    labels, _, _, _, w = read_gates(path)
    if len(labels) < 10:
        raise InputError("%s: %d samples, t-SNE needs 10 or more" % (path, len(labels)))
    idx = np.unique(np.linspace(0, len(labels) - 1, min(samples, len(labels))).astype(int))
    names = sorted(set(labels), key=labels.index)
    lab = np.array([names.index(labels[i]) for i in idx])
    perplexity = min(30.0, max(2.0, (len(idx) - 1) / 3.0))
    y = TSNE(n_components=2, perplexity=perplexity, init="pca", learning_rate="auto", random_state=0).fit_transform(w[idx])
    fig, ax = plt.subplots(figsize=(6, 5))
    for k, n in enumerate(names):
        m = lab == k
        ax.scatter(y[m, 0], y[m, 1], s=4, label=n)
    ax.set_title("t-SNE of gate activations (%d samples)" % len(idx), fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.legend(fontsize=7, markerscale=3)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "gates_tsne.png"), dpi=120)
    plt.close(fig)


def plot_ablation(analysis, out):
    ab = analysis.get("ablation")
    if not ab:
        return False
    rows = ab["terrains"]
    names = [r["terrain"] for r in rows]
    base = np.array([r["success_rate"] for r in rows])
    cut = np.array([r["ablated_success_rate"] for r in rows])  # terrains x experts
    n = cut.shape[1]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    width = 0.8 / (n + 1)
    xs = np.arange(len(names))
    ax.bar(xs, base, width, label="all experts", color="k")
    for e in range(n):
        ax.bar(xs + (e + 1) * width, cut[:, e], width, label="without expert %d" % e)
    ax.set_xticks(xs + 0.4 - width / 2)
    ax.set_xticklabels(names, fontsize=8)
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, ncol=n + 1)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "ablation.png"), dpi=120)
    plt.close(fig)
    return True


def plot_training(logs, out):
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    for path in logs:
        if not os.path.exists(path):
            raise InputError("%s: missing" % path)
        with open(path) as f:
            rows = list(csv.DictReader(f))
        for col in ("iteration", "mean_reward", "terrain_level"):
            if not rows or col not in rows[0]:
                raise InputError("%s: needs the column %s" % (path, col))
        try:
            it = [float(r["iteration"]) for r in rows]
            a.plot(it, [float(r["mean_reward"]) for r in rows], lw=1, label=os.path.basename(path))
            b.plot(it, [float(r["terrain_level"]) for r in rows], lw=1, label=os.path.basename(path))
        except ValueError:
            raise InputError("%s: not a number" % path)
    a.set_xlabel("iteration")
    a.set_ylabel("mean reward per step")
    b.set_xlabel("iteration")
    b.set_ylabel("mean terrain level")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "training_curves.png"), dpi=120)
    plt.close(fig)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir")
    p.add_argument("--out")
    p.add_argument("--training", nargs="*", default=[])
    p.add_argument("--robot", type=int, default=0)
    p.add_argument("--tsne-samples", type=int, default=3000)
    a = p.parse_args(argv)
    out = a.out or a.dir
    os.makedirs(out, exist_ok=True)
    try:
        path = os.path.join(a.dir, "analysis.json")
        if not os.path.exists(path):
            raise InputError("%s: missing" % path)
        try:
            with open(path) as f:
                analysis = json.load(f)
        except ValueError as e:
            raise InputError("%s: %s" % (path, e))
        written = []
        course = os.path.join(a.dir, "gates_course.csv")
        if "course" in analysis:
            plot_course(course, out, a.robot, analysis["course"].get("labels", []))
            written.append("course_activation.png")
        plot_tsne(os.path.join(a.dir, "gates_terrains.csv"), out, a.tsne_samples)
        written.append("gates_tsne.png")
        if plot_ablation(analysis, out):
            written.append("ablation.png")
        if a.training:
            plot_training(a.training, out)
            written.append("training_curves.png")
    except InputError as e:
        print("plot_analysis.py: %s" % e, file=sys.stderr)
        return 1
    print("wrote " + ", ".join(os.path.join(out, w) for w in written))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
