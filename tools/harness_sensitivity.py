#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Sensitivity of the benchmark's ranking to the kinematic harness's modelling parameters.

Runs cmoe_benchmark for every controller (built-in: zero, scripted, aware; or model files)
with the harness at its defaults and with each swept parameter moved (the joints' effective
inertia, the contact epsilon, the support polygon's margin: what the harness invents rather
than measures), and reports, per terrain, the success rates and whether the controllers'
order changes. A pair of controllers whose 95 % intervals are apart at the defaults and apart
the other way round under a setting is a flip; the harness's ranking is only worth something
where there are none.

  tools/harness_sensitivity.py [--bench build/release/tools/cmoe_benchmark]
      [--controllers zero,scripted,aware|MODEL,...] [--robots 100] [--terrains a,b,..]
      [--threads 2] [--json out.json] [--markdown out.md]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

# (label, [--harness NAME=VALUE, ...]); the first is the reference
SETTINGS = [
    ("defaults", []),
    ("joint inertia x0.5", ["joint_inertia_scale=0.5"]),
    ("joint inertia x2", ["joint_inertia_scale=2"]),
    ("contact epsilon 0.005 m", ["contact_epsilon=0.005"]),
    ("contact epsilon 0.02 m", ["contact_epsilon=0.02"]),
    ("support margin 0 / 0.04 m", ["support_margin_x=0", "support_margin_y=0.04"]),
    ("support margin 0.04 / 0.12 m", ["support_margin_x=0.04", "support_margin_y=0.12"]),
]
BUILT_IN = ("zero", "scripted", "aware")


def run(bench, controller, overrides, args):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "r.json")
        cmd = [bench] + (["--controller", controller] if controller in BUILT_IN else [controller])
        cmd += ["--robots", str(args.robots), "--threads", str(args.threads), "--terrains", args.terrains,
                "--difficulty", str(args.difficulty), "--json", out]
        for o in overrides:
            cmd += ["--harness", o]
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if p.returncode != 0:
            sys.exit("%s failed (%d): %s" % (" ".join(cmd), p.returncode, p.stderr.strip()))
        with open(out) as f:
            r = json.load(f)
    return {t["terrain"]: t for t in r["terrains"]}


def flips(ref, res, controllers, terrain):
    """Pairs apart one way at the reference and apart the other way here."""
    out = []
    for i, a in enumerate(controllers):
        for b in controllers[i + 1:]:
            ra, rb = ref[a][terrain], ref[b][terrain]
            sa, sb = res[a][terrain], res[b][terrain]
            if ra["success_ci95"][0] > rb["success_ci95"][1] and sb["success_ci95"][0] > sa["success_ci95"][1]:
                out.append((a, b))
            if rb["success_ci95"][0] > ra["success_ci95"][1] and sa["success_ci95"][0] > sb["success_ci95"][1]:
                out.append((b, a))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bench", default="build/release/tools/cmoe_benchmark")
    ap.add_argument("--controllers", default="zero,scripted,aware")
    ap.add_argument("--robots", type=int, default=100)
    ap.add_argument("--terrains", default="flat,slope,stairs_up,gap,hurdle,mix2")
    ap.add_argument("--difficulty", type=float, default=0.5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json")
    ap.add_argument("--markdown")
    args = ap.parse_args()
    if not os.access(args.bench, os.X_OK):
        sys.exit("%s: not an executable (build the tools first, or pass --bench)" % args.bench)
    controllers = args.controllers.split(",")
    terrains = args.terrains.split(",")
    results = []  # per setting: {controller: {terrain: result}}
    for label, overrides in SETTINGS:
        res = {}
        for c in controllers:
            print("%-30s %-10s" % (label, os.path.basename(c)), end=" ", flush=True)
            res[c] = run(args.bench, c, overrides, args)
            print(" ".join("%s %.2f" % (t, res[c][t]["success_rate"]) for t in terrains), flush=True)
        results.append((label, overrides, res))

    ref = results[0][2]
    names = [os.path.basename(c) for c in controllers]
    lines = ["| setting | " + " | ".join(terrains) + " | flips |",
             "| --- | " + " | ".join("---" for _ in terrains) + " | --- |"]
    total_flips = 0
    report = []
    for label, overrides, res in results:
        cells, fl = [], []
        for t in terrains:
            cells.append(" / ".join("%.2f" % res[c][t]["success_rate"] for c in controllers))
            fl += ["%s: %s < %s" % (t, os.path.basename(b), os.path.basename(a)) for a, b in flips(ref, res, controllers, t)]
        total_flips += len(fl)
        lines.append("| %s | %s | %s |" % (label, " | ".join(cells), "; ".join(fl) if fl else "none"))
        report.append({"setting": label, "harness": overrides, "flips": fl,
                       "results": {os.path.basename(c): res[c] for c in controllers}})
    table = ("Success rate per terrain, %s (%d robots each, difficulty %.2f):\n\n" %
             (" / ".join(names), args.robots, args.difficulty)) + "\n".join(lines) + "\n"
    print()
    print(table)
    print("flips: %d" % total_flips)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(table)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"controllers": names, "terrains": terrains, "robots": args.robots,
                       "difficulty": args.difficulty, "settings": report, "flips": total_flips}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
