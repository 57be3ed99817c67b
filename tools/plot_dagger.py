#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""DAgger chains side by side, round by round (tools/dagger.sh's output directories):

    /usr/bin/python3 tools/plot_dagger.py LABEL=DIR[,DIR...] [LABEL=DIR[,DIR...] ...] [--out FIG.png]

For every chain, the models DIR/me.cmoe (round 0, the clone) and DIR/md1.cmoe, DIR/md2.cmoe, ...
that have a benchmark (DIR/<model>.bench, cmoe_benchmark's table, which dagger.sh writes), and,
where they exist, the benchmark up stairs and on mix2 of `dagger.sh --recipe rough`
(DIR/<model>.rough.bench, its terrains named with their difficulty: stairs_up@0.30) and the gate
analysis DIR/an_<model stem>/analysis.json (`cmoe_analyze
DIR/mdK.cmoe --no-course --no-ablation --out DIR/an_mdK`). Prints a Markdown table, a row per
chain and round: success rate with its 95 % interval and mean distance per terrain of the
benchmark, and the gates' silhouette, NMI, mean Jensen-Shannon divergence (bits) and mean
entropy / ln N over the analysis's terrains. Then the training curve: a row per chain and round
with the model's own episodes on the training task, as the next round's probe ran them
(DIR/dg*.log, cmoe_reward_probe's report: the episodes' mean length of at most how many steps,
and the reward per step), per terrain. With --out, a figure: mean distance on each terrain,
the gates' NMI and the training task's reward per step against the round, a line per chain.

Several directories under one label are that variant's chains with other seeds (dagger.sh
--seed S), in the order given: their rows are named LABEL #0, LABEL #1, ... and a last table
pools them at the last round they all have, per terrain of the benchmark: the success rate
over every robot of every chain with its 95 % Wilson interval and the chains' own rates, and
the mean distance with the chains' standard deviation; the gates' metrics as mean and standard
deviation over the chains that have them. The figure then draws the chains' mean, their range
shaded.

Exit status 0; 1 on a missing or malformed input (the message names it); 77 without matplotlib
(for --out).
"""
import argparse
import collections
import json
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from summarize_runs import fmt, mean_sd, wilson  # noqa: E402


class InputError(Exception):
    pass


# a chain's model: its round, benchmark rows, gate metrics (or None) and probe rows
Round = collections.namedtuple("Round", "k bench gates probe")


ROW = re.compile(r"^(\S+)\s+([0-9.]+)\s+\[([0-9.]+),\s*([0-9.]+)\]\s+(-?[0-9.]+) m\s")


DIFFICULTY = re.compile(r"\bdifficulty ([0-9.]+)")
ROBOTS = re.compile(r"\b([0-9]+) robots per terrain")


def read_bench(path, tag=False):
    """{terrain: (success rate, ci low, ci high, distance, robots)} from cmoe_benchmark's table
    (robots: from the heading, None when it does not say); with tag, each terrain named with
    the difficulty of the table's heading (stairs_up@0.30)."""
    try:
        with open(path) as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise InputError(f"{path}: {e.strerror}")
    rows = {}
    header = False
    suffix = None if tag else ""
    robots = None
    for n, line in enumerate(lines, 1):
        if line.startswith("#"):
            m = DIFFICULTY.search(line)
            if tag and m and suffix is None:
                suffix = "@" + m.group(1)
            m = ROBOTS.search(line)
            if m and robots is None:
                robots = int(m.group(1))
            continue
        if not line.strip():
            continue
        if line.startswith("terrain"):
            header = True
            continue
        m = ROW.match(line)
        if not header or not m:
            raise InputError(f"{path}:{n}: not a row of cmoe_benchmark's table: {line[:60]!r}")
        if suffix is None:
            raise InputError(f"{path}:{n}: a row before the heading that names the difficulty")
        rows[m.group(1) + suffix] = tuple(float(m.group(k)) for k in range(2, 6)) + (robots,)
    if not rows:
        raise InputError(f"{path}: no terrain rows")
    return rows


def read_gates(path):
    """(silhouette, NMI, mean JS, mean entropy) of cmoe_analyze's analysis.json, or None."""
    if not os.path.exists(path):
        return None
    try:
        with open(path) as f:
            t = json.load(f)["terrains"]
        return tuple(float(t[k]) for k in ("silhouette", "nmi", "mean_js", "mean_entropy"))
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise InputError(f"{path}: not cmoe_analyze's analysis ({e})")


PROBE_HEAD = re.compile(r"^# the training task on an? (\S+) runway \(difficulty [0-9.]+\), \S+ episodes of at most (\S+) steps")
PROBE_POLICY = re.compile(r"^policy\s+([0-9.]+)\s+(-?[0-9.]+)\s")
PROBE_MODEL = re.compile(r"^\(policy (\S+), ")


def read_probes(d):
    """{model stem: {terrain: (mean episode length, steps at most, reward per step)}} from the
    chain's probe reports (DIR/dg*.log), each of the episodes its model drove. An empty report
    is a probe still running: left out."""
    out = {}
    for name in sorted(os.listdir(d)):
        if not (name.startswith("dg") and name.endswith(".log")):
            continue
        path = os.path.join(d, name)
        try:
            with open(path) as f:
                lines = f.read().splitlines()
        except OSError as e:
            raise InputError(f"{path}: {e.strerror}")
        if not lines:
            continue
        head = PROBE_HEAD.match(lines[0])
        row = next((m for m in map(PROBE_POLICY.match, lines) if m), None)
        model = next((m for m in map(PROBE_MODEL.match, lines) if m), None)
        if not head or not row or not model:
            raise InputError(f"{path}: not a report of cmoe_reward_probe --policy (its heading, "
                             "the policy's row and the model's line)")
        stem = os.path.basename(model.group(1))
        stem = stem[:-5] if stem.endswith(".cmoe") else stem
        out.setdefault(stem, {})[head.group(1)] = (float(row.group(1)), float(head.group(2)), float(row.group(2)))
    return out


def model_stem(k):
    """The file stem of round k's model: me (the clone), then md1, md2, ..."""
    return "me" if k == 0 else f"md{k}"


def read_chain(d):
    """[Round] for the chain's models that have a benchmark."""
    out = []
    for k in range(0, 100):
        stem = model_stem(k)
        bench = os.path.join(d, stem + ".cmoe.bench")
        if not os.path.exists(bench):
            if k == 0:
                raise InputError(f"{bench}: missing (the chain's clone and its benchmark)")
            break
        rows = read_bench(bench)
        rough = os.path.join(d, stem + ".cmoe.rough.bench")
        if os.path.exists(rough):
            rows.update(read_bench(rough, tag=True))
        out.append(Round(k, rows, read_gates(os.path.join(d, "an_" + stem, "analysis.json")), {}))
    probes = read_probes(d)
    return [r._replace(probe=probes.get(model_stem(r.k), {})) for r in out]


def keys_in_order(chains, field):
    """The terrains of every round's `field` (bench or probe), in the order they first appear."""
    keys = []
    for _, rounds in chains:
        for rnd in rounds:
            keys += [t for t in getattr(rnd, field) if t not in keys]
    return keys


def table(chains):
    terrains = keys_in_order(chains, "bench")
    head = "| chain | round | " + " | ".join(f"{t}: SR [95 % CI], distance" for t in terrains) + \
           " | gates: silhouette, NMI, JS, entropy |"
    lines = [head, "|" + " --- |" * (3 + len(terrains))]
    for label, rounds in chains:
        for k, rows, gates, _ in rounds:
            cells = []
            for t in terrains:
                r = rows.get(t)
                cells.append(f"{r[0]:.2f} [{r[1]:.3f}, {r[2]:.3f}], {r[3]:.2f} m" if r else "")
            g = ", ".join(f"{v:.3f}" for v in gates) if gates else ""
            lines.append(f"| {label} | {k} | " + " | ".join(cells) + f" | {g} |")
    terrains = keys_in_order(chains, "probe")
    if terrains:
        lines += ["", "| chain | round | " + " | ".join(f"{t}: episode length, reward per step" for t in terrains) + " |",
                  "|" + " --- |" * (2 + len(terrains))]
        for label, rounds in chains:
            for k, _, _, probe in rounds:
                if not probe:
                    continue
                cells = [f"{probe[t][0]:.1f} of {probe[t][1]:.0f}, {probe[t][2]:.5f}" if t in probe else "" for t in terrains]
                lines.append(f"| {label} | {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def pooled(groups):
    """The table of the labels with several chains, at the last round all of them have."""
    groups = [(label, runs) for label, runs in groups if len(runs) > 1]
    if not groups:
        return ""
    terrains = keys_in_order([c for _, runs in groups for c in runs], "bench")
    lines = ["| variant | round | chains | " + " | ".join(f"{t}: SR [95 % CI] (the chains'), distance ± sd" for t in terrains) +
             " | gates: silhouette, NMI, JS, entropy (mean ± sd) |", "|" + " --- |" * (4 + len(terrains))]
    for label, runs in groups:
        k = min(len(rounds) for _, rounds in runs) - 1
        at = [rounds[k] for _, rounds in runs]
        cells = []
        for t in terrains:
            rows = [rnd.bench.get(t) for rnd in at]
            if any(r is None for r in rows):
                cells.append("")
                continue
            if any(r[4] is None for r in rows):
                raise InputError(f"{label}, round {k}, {t}: a benchmark whose heading does not say how many robots")
            wins, n = sum(round(r[0] * r[4]) for r in rows), sum(r[4] for r in rows)
            lo, hi = wilson(wins, n)
            m, sd = mean_sd([r[3] for r in rows])
            cells.append(f"{wins / n:.3f} [{lo:.3f}, {hi:.3f}] ({' / '.join(f'{r[0]:.2f}' for r in rows)}), {fmt(m)} ± {fmt(sd)} m")
        gates = [rnd.gates for rnd in at if rnd.gates]
        g = ""
        if gates:
            g = ", ".join("%s ± %s" % tuple(fmt(v, 3) for v in mean_sd([x[i] for x in gates])) for i in range(4))
            if len(gates) < len(at):  # (the chains with an analysis at that round)
                g += f" ({len(gates)} of {len(at)})"
        lines.append(f"| {label} | {k} | {len(at)} | " + " | ".join(cells) + f" | {g} |")
    return "\n".join(lines)


def plot(groups, out):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        print(f"plot_dagger.py: {e} (install python3-matplotlib)", file=sys.stderr)
        return 77
    chains = [c for _, runs in groups for c in runs]
    terrains = keys_in_order(chains, "bench")
    probed = keys_in_order(chains, "probe")
    n = len(terrains) + 1 + (1 if probed else 0)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6))
    gate_ax = axes[len(terrains)]

    def draw(ax, runs, value, **style):  # the chains' mean against the round, their range shaded
        ks = sorted({rnd.k for _, rounds in runs for rnd in rounds})
        pts = []
        for k in ks:
            vs = [value(rnd) for _, rounds in runs for rnd in rounds if rnd.k == k]
            vs = [v for v in vs if v is not None]
            if vs:
                pts.append((k, sum(vs) / len(vs), min(vs), max(vs)))
        if not pts:
            return
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", **style)
        if len(runs) > 1:
            ax.fill_between([p[0] for p in pts], [p[2] for p in pts], [p[3] for p in pts], color=style["color"], alpha=0.15)

    for i, (label, runs) in enumerate(groups):
        colour = f"C{i % 10}"  # (one colour per label in every panel, the gates' too)
        name = label if len(runs) == 1 else f"{label} ({len(runs)} chains)"
        for ax, t in zip(axes, terrains):
            draw(ax, runs, lambda rnd: rnd.bench[t][3] if t in rnd.bench else None, color=colour, label=name)
        draw(gate_ax, runs, lambda rnd: rnd.gates[1] if rnd.gates else None, color=colour, label=name)
        for j, t in enumerate(probed):  # (a line style per terrain)
            draw(axes[-1], runs, lambda rnd: rnd.probe[t][2] if t in rnd.probe else None, color=colour,
                 linestyle=("-", "--", ":", "-.")[j % 4], label=f"{name}, {t}")
    for ax, t in zip(axes, terrains):
        ax.set_title(f"{t}: mean distance (m)")
        ax.set_xlabel("DAgger round (0: the clone)")
    gate_ax.set_title("gates: NMI with the terrain")
    gate_ax.set_xlabel("DAgger round (0: the clone)")
    if probed:
        axes[-1].set_title("training task: reward per step")
        axes[-1].set_xlabel("DAgger round (0: the clone)")
        axes[-1].legend(fontsize=6)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return 0


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("chains", nargs="+", metavar="LABEL=DIR[,DIR...]")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    try:
        groups = []
        for spec in a.chains:
            label, eq, dirs = spec.partition("=")
            dirs = dirs.split(",") if dirs else []
            if not eq or not label or not dirs or not all(dirs):
                raise InputError(f"'{spec}': expected LABEL=DIR or LABEL=DIR,DIR,...")
            groups.append((label, [(label if len(dirs) == 1 else f"{label} #{i}", read_chain(d)) for i, d in enumerate(dirs)]))
        text, seeds = table([c for _, runs in groups for c in runs]), pooled(groups)
    except InputError as e:
        print(f"plot_dagger.py: {e}", file=sys.stderr)
        return 1
    print(text)
    if seeds:
        print("\n" + seeds)
    if a.out:
        rc = plot(groups, a.out)
        if rc:
            return rc
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
