#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Tests of the Python tools: the cmoe file codec, the checkpoint exporter and the fixture
generators (the committed fixtures must be what the generators produce).

    /usr/bin/python3 tools/python/test_tools.py

Exit status 77 when torch is not importable (CTest counts that as skipped).
"""
import contextlib
import io
import json
import math
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))

try:
    import torch
except ImportError:
    print("torch is not importable by %s; skipped" % sys.executable)
    sys.exit(77)

import cmoe_file  # noqa: E402
import cmoe_twin  # noqa: E402
import export_checkpoint  # noqa: E402
import harness_sensitivity  # noqa: E402


class MsgpackCodec(unittest.TestCase):
    def test_round_trip(self):
        doc = {"a": [1, -1, -33, 200, 70000, 2 ** 40, -2 ** 40, 0.5, -1e300, True, False, None],
               "s" * 40: "x" * 300, "b": bytes(range(256)) * 300, "nested": {str(i): [i] * 20 for i in range(20)}}
        self.assertEqual(cmoe_file.msgpack_loads(cmoe_file.msgpack_dumps(doc)), doc)

    def test_truncated_is_an_error(self):
        data = cmoe_file.msgpack_dumps({"k": bytes(100)})
        with self.assertRaises(ValueError):
            cmoe_file.msgpack_loads(data[:-10])


class Exporter(unittest.TestCase):
    def checkpoint(self, d, sd, name="model_3.pt"):
        path = os.path.join(d, name)
        torch.save({"model_state_dict": sd, "iter": 3}, path)
        return path

    def test_variants_export_and_round_trip(self):
        counts = {"cmoe": 2566571, "vanilla_moe": 2449374, "base": 2542998}
        with tempfile.TemporaryDirectory() as d:
            for variant, count in counts.items():
                model = cmoe_twin.ActorCritic(cmoe_twin.official_config(variant))
                sd = model.state_dict()
                self.assertEqual(sum(t.numel() for t in sd.values()), count)
                for ext in (".cmoe", ".json"):
                    out = os.path.join(d, variant + ext)
                    config = export_checkpoint.export(self.checkpoint(d, sd), out)
                    self.assertEqual(config["variant"], variant)
                    kind, cfg, meta, tensors = cmoe_file.read_model(out)
                    self.assertEqual(kind, "cmoe_actor_critic")
                    self.assertEqual(meta["iteration"], 3)
                    self.assertEqual(list(tensors), list(sd))
                    for k in sd:
                        self.assertTrue(torch.equal(tensors[k], sd[k]), k)
                    if ext == ".json":
                        break

    def test_refusals_name_the_keys(self):
        model = cmoe_twin.ActorCritic(cmoe_twin.official_config("cmoe"))
        sd = dict(model.state_dict())
        sd["experts.1.critic.2.weight"] = torch.zeros(5, 5)
        del sd["terrain_projector.4.bias"]
        sd["contrastive_head.weight"] = torch.zeros(2)
        sd["std"] = sd["std"].clone()
        sd["std"][0] = float("nan")
        with tempfile.TemporaryDirectory() as d:
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                rc = export_checkpoint.main([self.checkpoint(d, sd), os.path.join(d, "out.cmoe")])
            self.assertEqual(rc, 1)
            msg = err.getvalue()
            for needle in ("experts.1.critic.2.weight has shape [5, 5], expected [256, 512]",
                           "missing key terrain_projector.4.bias", "unexpected key contrastive_head.weight",
                           "std holds NaN or Inf"):
                self.assertIn(needle, msg)
            self.assertFalse(os.path.exists(os.path.join(d, "out.cmoe")))

    def test_unknown_structure_is_refused(self):
        with tempfile.TemporaryDirectory() as d:
            path = self.checkpoint(d, {"layer.weight": torch.zeros(3, 3)})
            with self.assertRaises(export_checkpoint.ExportError):
                export_checkpoint.export(path, os.path.join(d, "x.cmoe"))

    def test_height_grid_is_required_when_not_77(self):
        c = cmoe_twin.official_config("cmoe")
        c["observation"]["height_rows"], c["observation"]["height_cols"] = 5, 4
        c["terrain_estimator"]["n_input"] = 20
        sd = cmoe_twin.ActorCritic(c).state_dict()
        with tempfile.TemporaryDirectory() as d:
            path = self.checkpoint(d, sd)
            with self.assertRaises(export_checkpoint.ExportError):
                export_checkpoint.export(path, os.path.join(d, "x.cmoe"))
            cfg = export_checkpoint.export(path, os.path.join(d, "x.cmoe"), height_grid=(5, 4))
            self.assertEqual(cfg["observation"]["height_rows"], 5)


def same_fixture(test, a, b, path):
    """Structure, strings and integers equal; floats equal to 1e-5 relative (plus 1e-7 absolute;
    a tensor's data relative to its largest value), because the last bits of torch's float32 results depend on the BLAS it runs on (Debian's
    reference BLAS or OpenBLAS)."""
    if isinstance(b, dict):
        test.assertIsInstance(a, dict, path)
        test.assertEqual(sorted(a.keys()), sorted(b.keys()), path)
        for k in b:
            same_fixture(test, a[k], b[k], path + "/" + k)
    elif isinstance(b, list):
        test.assertIsInstance(a, list, path)
        test.assertEqual(len(a), len(b), path)
        if b and all(isinstance(y, float) for y in b):
            # a tensor's data: measured against the tensor's scale, as the C++ tests do
            scale = max(abs(y) for y in b)
            worst = max(abs(x - y) for x, y in zip(a, b))
            if worst > 1e-7 + 1e-5 * scale:
                test.fail("%s: max difference %g at scale %g" % (path, worst, scale))
            return
        for i, (x, y) in enumerate(zip(a, b)):
            same_fixture(test, x, y, path + "/" + str(i))
    elif isinstance(b, float) and not isinstance(b, bool):
        test.assertIsInstance(a, (int, float), path)
        if abs(a - b) > 1e-7 + 1e-5 * abs(b):
            test.fail("%s: %r != %r" % (path, a, b))
    else:
        test.assertEqual(a, b, path)


class Fixtures(unittest.TestCase):
    """The committed fixtures are what the generators write (floats to 1e-5 relative)."""

    def regenerate(self, script, names):
        with tempfile.TemporaryDirectory() as d:
            args = [sys.executable, os.path.join(ROOT, "tools", "golden", script)]
            single = script in ("make_nn_golden.py", "make_contrastive_golden.py", "make_ppo_golden.py", "make_analysis_golden.py")
            args.append(os.path.join(d, names[0]) if single else d)
            subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
            for n in names:
                with open(os.path.join(d, n)) as a, open(os.path.join(ROOT, "tests", "golden", n)) as b:
                    same_fixture(self, json.load(a), json.load(b), n)

    def test_nn_fixture(self):
        self.regenerate("make_nn_golden.py", ["nn.json"])

    def test_network_fixtures(self):
        self.regenerate("make_network_golden.py", ["network.json", "exported_small_cmoe.json", "exported_small_policy.json"])

    def test_contrastive_fixture(self):
        self.regenerate("make_contrastive_golden.py", ["contrastive.json"])

    def test_ppo_fixture(self):
        self.regenerate("make_ppo_golden.py", ["ppo.json"])

    def test_analysis_fixture(self):
        self.regenerate("make_analysis_golden.py", ["analysis.json"])


class SensitivityFlips(unittest.TestCase):
    @staticmethod
    def result(lo, hi):
        return {"t": {"success_ci95": [lo, hi], "success_rate": 0.5 * (lo + hi)}}

    def test_a_reversal_with_intervals_apart_both_times_is_a_flip(self):
        ref = {"a": self.result(0.8, 0.9), "b": self.result(0.1, 0.2)}
        flipped = {"a": self.result(0.1, 0.2), "b": self.result(0.8, 0.9)}
        self.assertEqual(harness_sensitivity.flips(ref, flipped, ["a", "b"], "t"), [("a", "b")])
        self.assertEqual(harness_sensitivity.flips(ref, ref, ["a", "b"], "t"), [])

    def test_overlapping_intervals_are_not_a_flip(self):
        ref = {"a": self.result(0.8, 0.9), "b": self.result(0.1, 0.2)}
        close = {"a": self.result(0.4, 0.6), "b": self.result(0.5, 0.7)}  # reversed, not apart
        self.assertEqual(harness_sensitivity.flips(ref, close, ["a", "b"], "t"), [])
        tied = {"a": self.result(0.1, 0.3), "b": self.result(0.2, 0.4)}  # apart only under the setting
        self.assertEqual(harness_sensitivity.flips(tied, ref, ["a", "b"], "t"), [])



class PlotAnalysis(unittest.TestCase):
    """tools/plot_analysis.py on a synthetic cmoe_analyze directory, and its refusals."""

    @staticmethod
    def write_dir(d, bad_line=False):
        with open(os.path.join(d, "gates_terrains.csv"), "w") as f:
            f.write("label,robot,time,x,y,w0,w1,w2\n")
            for k, name in enumerate(["flat", "gap"]):
                for i in range(30):
                    w = [0.1, 0.1, 0.1]
                    w[k] = 0.8
                    f.write("%s,%d,%.2f,%.2f,1.5,%g,%g,%g\n" % (name, i % 3, 0.02 * i, 1 + 0.01 * i, *w))
            if bad_line:
                f.write("gap,1,0.1\n")
        with open(os.path.join(d, "gates_course.csv"), "w") as f:
            f.write("label,robot,time,x,y,w0,w1,w2\n")
            for i in range(40):
                f.write("%s,0,%.2f,%.2f,1.5,0.2,0.3,0.5\n" % ("hurdle" if i < 20 else "slope", 0.02 * i, 1 + 0.4 * i))
        with open(os.path.join(d, "analysis.json"), "w") as f:
            json.dump({"course": {"labels": ["hurdle", "slope", "stairs_down", "gap"]},
                       "ablation": {"terrains": [{"terrain": "flat", "success_rate": 0.9, "ablated_success_rate": [0.9, 0.1, 0.8]},
                                                 {"terrain": "gap", "success_rate": 0.7, "ablated_success_rate": [0.6, 0.7, 0.0]}]}}, f)

    def run_plot(self, args):
        try:
            import plot_analysis
        except SystemExit:
            self.skipTest("matplotlib or scikit-learn is missing")
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
            rc = plot_analysis.main(args)
        return rc, err.getvalue()

    def test_figures_are_written(self):
        with tempfile.TemporaryDirectory() as d:
            self.write_dir(d)
            log = os.path.join(d, "train.csv")
            with open(log, "w") as f:
                f.write("iteration,mean_reward,terrain_level\n0,0.1,0\n1,0.3,0.4\n")
            rc, err = self.run_plot([d, "--tsne-samples", "40", "--training", log])
            self.assertEqual(rc, 0, err)
            for n in ("course_activation.png", "gates_tsne.png", "ablation.png", "training_curves.png"):
                p = os.path.join(d, n)
                self.assertTrue(os.path.getsize(p) > 5000, n)
                with open(p, "rb") as f:
                    self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n", n)

    def test_bad_inputs_are_named(self):
        with tempfile.TemporaryDirectory() as d:
            self.write_dir(d, bad_line=True)
            rc, err = self.run_plot([d])
            self.assertEqual(rc, 1)
            self.assertIn("gates_terrains.csv:62", err)
            os.remove(os.path.join(d, "analysis.json"))
            rc, err = self.run_plot([d])
            self.assertEqual(rc, 1)
            self.assertIn("analysis.json: missing", err)
            self.write_dir(d)
            log = os.path.join(d, "train.csv")
            with open(log, "w") as f:
                f.write("iteration,mean_reward\n0,1\n")
            rc, err = self.run_plot([d, "--training", log])
            self.assertEqual(rc, 1)
            self.assertIn("terrain_level", err)


class PlotDagger(unittest.TestCase):
    """tools/plot_dagger.py on synthetic chain directories: the table's rows are the benchmark's
    and the analysis's numbers, the rounds stop at the first missing benchmark, and bad inputs
    are named."""

    ROWS = ("# m in the kinematic harness: 100 robots per terrain\n"
            "terrain            SR            95%% CI   distance     speed steps    slid ends (illegal/tilt/gap/time)\n"
            "flat            %.3f   [0.085, 0.221]     %.2f m   0.42 m/s  23.2 -0.02 m 34/48/0/18\n"
            "slope           0.000   [0.000, 0.037]     1.01 m   0.44 m/s   6.6 -0.01 m 19/79/0/2\n")

    def chain(self, d, rounds, gates_at=(), rate=0.1):
        os.makedirs(d, exist_ok=True)
        for k in range(rounds):
            stem = "me" if k == 0 else "md%d" % k
            with open(os.path.join(d, stem + ".cmoe.bench"), "w") as f:
                f.write(self.ROWS % (rate * k, 1.5 + 10 * rate * k))
            if k in gates_at:
                os.makedirs(os.path.join(d, "an_" + stem))
                with open(os.path.join(d, "an_" + stem, "analysis.json"), "w") as f:
                    json.dump({"terrains": {"silhouette": 0.5, "nmi": 0.25 + k / 100, "mean_js": 0.09, "mean_entropy": 0.93}}, f)

    def run_tool(self, args):
        import plot_dagger
        with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.redirect_stderr(io.StringIO()) as err:
            rc = plot_dagger.main(args)
        return rc, out.getvalue(), err.getvalue()

    def test_table_and_figure(self):
        with tempfile.TemporaryDirectory() as d:
            self.chain(os.path.join(d, "a"), 3, gates_at=(2,))
            self.chain(os.path.join(d, "b"), 2)
            with open(os.path.join(d, "b", "md5.cmoe.bench"), "w") as f:  # (after a gap: not read)
                f.write("garbage\n")
            fig = os.path.join(d, "f.png")
            rc, out, err = self.run_tool(["A=" + os.path.join(d, "a"), "B=" + os.path.join(d, "b"), "--out", fig])
            self.assertEqual(rc, 0, err)
            rows = [l for l in out.splitlines() if l.startswith("| A |") or l.startswith("| B |")]
            self.assertEqual(len(rows), 5)
            self.assertEqual(rows[2], "| A | 2 | 0.20 [0.085, 0.221], 3.50 m | 0.00 [0.000, 0.037], 1.01 m | 0.500, 0.270, 0.090, 0.930 |")
            self.assertTrue(rows[4].startswith("| B | 1 | 0.10 [0.085, 0.221], 2.50 m") and rows[4].endswith("|  |"))
            if os.path.exists(fig):  # (without matplotlib the tool exits 77 before writing it)
                with open(fig, "rb") as f:
                    self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")

    ROUGH = ("# m in the kinematic harness: 100 robots per terrain, difficulty 0.30, 0.8 m/s for 20 s\n"
             "terrain            SR            95%% CI   distance     speed steps    slid ends (illegal/tilt/gap/time)\n"
             "stairs_up       %.3f   [0.010, 0.085]     %.2f m   0.42 m/s  23.2 -0.02 m 34/48/0/18\n")

    def test_rough_benchmark_is_named_by_its_difficulty(self):
        # dagger.sh --recipe rough: DIR/<model>.rough.bench beside the benchmark, its terrains
        # named with the heading's difficulty, for the rounds that have it
        with tempfile.TemporaryDirectory() as d:
            self.chain(d, 2)
            with open(os.path.join(d, "md1.cmoe.rough.bench"), "w") as f:
                f.write(self.ROUGH % (0.03, 4.25))
            rc, out, err = self.run_tool(["R=" + d])
            self.assertEqual(rc, 0, err)
            lines = out.splitlines()
            self.assertIn("| stairs_up@0.30: SR [95 % CI], distance |", lines[0])
            self.assertTrue(lines[2].endswith("| 0.00 [0.000, 0.037], 1.01 m |  |  |"), lines[2])
            self.assertIn("| 0.00 [0.000, 0.037], 1.01 m | 0.03 [0.010, 0.085], 4.25 m |  |", lines[3])
            with open(os.path.join(d, "md1.cmoe.rough.bench"), "w") as f:  # (no heading: no difficulty)
                f.write((self.ROUGH % (0.03, 4.25)).split("\n", 1)[1])
            rc, _, err = self.run_tool(["R=" + d])
            self.assertEqual(rc, 1)
            self.assertIn("md1.cmoe.rough.bench:2: a row before the heading that names the difficulty", err)

    PROBE = ("# the training task on a %s runway (difficulty 0.50), 128 episodes of at most %d steps, no disturbances\n"
             "controller      length  reward/step   worst step     speed   falls: body contact/tilt/gap\n"
             "expert           462.4      0.03537      -1.0728   0.547 m/s   0/21/0\n"
             "policy           %.1f      %.5f      -4.1597   0.482 m/s   33/62/0\n"
             "(the reactive expert, torque labels, took up its plan again 5 and 61 times)\n"
             "(policy /elsewhere/%s, mixed with the labels by 0.00: mse(mean, label) 0.0951 per step)\n")

    def test_training_curve_from_the_probe_reports(self):
        # the model of round k drove the probe of round k + 1: its report names the model
        with tempfile.TemporaryDirectory() as d:
            self.chain(d, 3)
            for name, terrain, steps, length, reward, model in (
                    ("dg1.log", "flat", 500, 206.5, 0.0331, "me.cmoe"),
                    ("dg2f.log", "flat", 1000, 740.3, 0.0416, "md1.cmoe"),
                    ("dg2s.log", "slope", 1000, 115.7, 0.00859, "md1.cmoe")):
                with open(os.path.join(d, name), "w") as f:
                    f.write(self.PROBE % (terrain, steps, length, reward, model))
            open(os.path.join(d, "dg3.log"), "w").close()  # (a probe still running: left out)
            rc, out, err = self.run_tool(["P=" + d])
            self.assertEqual(rc, 0, err)
            lines = out.splitlines()
            at = lines.index("| chain | round | flat: episode length, reward per step | slope: episode length, reward per step |")
            self.assertEqual(lines[at + 2:], ["| P | 0 | 206.5 of 500, 0.03310 |  |",
                                              "| P | 1 | 740.3 of 1000, 0.04160 | 115.7 of 1000, 0.00859 |"])
            with open(os.path.join(d, "dg3.log"), "w") as f:  # (no policy row)
                f.write((self.PROBE % ("flat", 500, 1.0, 0.0, "md2.cmoe")).replace("policy   ", "other   "))
            rc, _, err = self.run_tool(["P=" + d])
            self.assertEqual(rc, 1)
            self.assertIn("dg3.log: not a report of cmoe_reward_probe --policy", err)

    def test_seeds_pooled_at_their_last_common_round(self):
        # two chains of one variant: rows M #0 and M #1, then the pooled table at round 1 (the
        # second chain stops there): 10 + 20 of 200 robots, the interval by hand (Wilson, z 1.96)
        with tempfile.TemporaryDirectory() as d:
            a, b = os.path.join(d, "a"), os.path.join(d, "b")
            self.chain(a, 3, gates_at=(1,), rate=0.1)
            self.chain(b, 2, rate=0.2)
            rc, out, err = self.run_tool(["M=%s,%s" % (a, b), "--out", os.path.join(d, "f.png")])
            self.assertEqual(rc, 0, err)
            lines = out.splitlines()
            self.assertEqual([l.split(" | ")[0] for l in lines if l.startswith("| M #")], ["| M #0"] * 3 + ["| M #1"] * 2)
            row = [l for l in lines if l.startswith("| M | ")]
            self.assertEqual(row, ["| M | 1 | 2 | 0.150 [0.107, 0.206] (0.10 / 0.20), 3.00 ± 0.71 m | "
                                   "0.000 [0.000, 0.019] (0.00 / 0.00), 1.01 ± 0.00 m | "
                                   "0.500 ± –, 0.260 ± –, 0.090 ± –, 0.930 ± – (1 of 2) |"])
            with open(os.path.join(b, "md1.cmoe.bench"), "w") as f:  # (a heading without the robots)
                f.write((self.ROWS % (0.2, 3.5)).replace("100 robots per terrain", "robots"))
            rc, _, err = self.run_tool(["M=%s,%s" % (a, b)])
            self.assertEqual(rc, 1)
            self.assertIn("M, round 1, flat: a benchmark whose heading does not say how many robots", err)
            rc, _, err = self.run_tool(["M=%s," % a])
            self.assertIn("expected LABEL=DIR", err)

    def test_bad_inputs_are_named(self):
        with tempfile.TemporaryDirectory() as d:
            rc, _, err = self.run_tool(["A=" + d])
            self.assertEqual(rc, 1)
            self.assertIn("me.cmoe.bench: missing", err)
            self.chain(d, 2)
            with open(os.path.join(d, "md1.cmoe.bench"), "a") as f:
                f.write("stairs 0.5 [0.1]\n")
            rc, _, err = self.run_tool(["A=" + d])
            self.assertEqual(rc, 1)
            self.assertIn("md1.cmoe.bench:5", err)
            rc, _, err = self.run_tool([d])
            self.assertIn("expected LABEL=DIR", err)


class SummarizeRuns(unittest.TestCase):
    """tools/summarize_runs.py on synthetic runs: pooled rates, Wilson intervals against SciPy's,
    the seeds' spread, the specialisation means, and its refusals."""

    @staticmethod
    def write_run(root, variant, seed, flat, gap, spec=None):
        d = os.path.join(root, variant, "seed%d" % seed)
        os.makedirs(d)
        terrains = []
        for name, (succ, n, dist) in (("flat", flat), ("gap", gap)):
            terrains.append({"terrain": name, "successes": succ, "robots": n, "success_rate": succ / n,
                             "mean_distance": dist})
        a = {"benchmark": {"terrains": terrains}}
        if spec:
            a["terrains"] = spec
        with open(os.path.join(d, "analysis.json"), "w") as f:
            json.dump(a, f)
        with open(os.path.join(d, "log.csv"), "w") as f:
            f.write("iteration,mean_reward,terrain_level\n")
            for i in range(30):
                f.write("%d,%g,%g\n" % (i + 1, 0.001 * i * seed, 0.1 * i))

    def test_table_and_intervals(self):
        import summarize_runs
        with tempfile.TemporaryDirectory() as d:
            self.write_run(d, "cmoe", 1, (8, 10, 4.0), (0, 10, 0.5), {"silhouette": 0.5, "nmi": 0.6, "mean_js": 0.2, "mean_entropy": 0.4})
            self.write_run(d, "cmoe", 2, (10, 10, 6.0), (1, 10, 1.5), {"silhouette": 0.3, "nmi": 0.4, "mean_js": 0.1, "mean_entropy": 0.6})
            self.write_run(d, "base", 1, (5, 10, 3.0), (0, 10, 0.2))
            with contextlib.redirect_stdout(io.StringIO()) as out:
                rc = summarize_runs.main([d, "--no-plots"])
            self.assertEqual(rc, 0)
            with open(os.path.join(d, "summary.json")) as f:
                s = json.load(f)
            c = s["terrains"]["flat"]["cmoe"]
            self.assertEqual(c["robots"], 20)
            self.assertAlmostEqual(c["success_rate"], 0.9)
            self.assertEqual(c["seed_rates"], [0.8, 1.0])
            self.assertAlmostEqual(c["distance_mean"], 5.0)
            self.assertAlmostEqual(c["distance_sd_seeds"], math.sqrt(2.0))
            # Wilson by hand for 18 of 20: centre (p + z^2/2n) / (1 + z^2/n), half-width
            z = 1.959963984540054
            centre = (0.9 + z * z / 40) / (1 + z * z / 20)
            half = z * math.sqrt(0.9 * 0.1 / 20 + z * z / 1600) / (1 + z * z / 20)
            self.assertAlmostEqual(c["ci95"][0], centre - half, places=12)
            self.assertAlmostEqual(c["ci95"][1], centre + half, places=12)
            try:
                from scipy.stats import binomtest
                ci = binomtest(18, 20).proportion_ci(method="wilson")
                self.assertAlmostEqual(c["ci95"][0], ci.low, places=9)
                self.assertAlmostEqual(c["ci95"][1], ci.high, places=9)
                g = binomtest(0, 10).proportion_ci(method="wilson")
                self.assertAlmostEqual(s["terrains"]["gap"]["base"]["ci95"][1], g.high, places=9)
            except ImportError:
                pass
            sp = s["specialisation"]["cmoe"]
            self.assertAlmostEqual(sp["silhouette"]["mean"], 0.4)
            self.assertAlmostEqual(sp["nmi"]["sd"], math.sqrt(0.02))
            self.assertNotIn("base", s["specialisation"])
            md = out.getvalue()
            self.assertIn("| flat | 50 % [24, 76] (50) | 90 % [70, 97] (80 / 100) |", md)
            self.assertIn("| CMoE | 0.400 ± 0.141 |", md)

    def test_bad_inputs_are_named(self):
        import summarize_runs
        with tempfile.TemporaryDirectory() as d:
            with contextlib.redirect_stderr(io.StringIO()) as err:
                self.assertEqual(summarize_runs.main([d]), 1)
            self.assertIn("no VARIANT/SEED/analysis.json", err.getvalue())
            os.makedirs(os.path.join(d, "cmoe", "seed1"))
            with open(os.path.join(d, "cmoe", "seed1", "analysis.json"), "w") as f:
                f.write("{\"terrains\": {}}")
            with contextlib.redirect_stderr(io.StringIO()) as err:
                self.assertEqual(summarize_runs.main([d]), 1)
            self.assertIn("no benchmark report", err.getvalue())


class FitPolicyBlind(unittest.TestCase):
    """fit_policy.py --ignore-last-action on a hand-made dump whose labels copy the last action:
    the fitted first layers have exact zeros on the last action's inputs, and moved elsewhere."""

    def test_the_last_action_columns_stay_zero(self):
        import numpy as np
        import cmoe_file
        here = os.path.dirname(os.path.abspath(__file__))
        model = os.path.join(here, "..", "..", "models", "cmoe_small_harness.cmoe")
        _, config, _, start = cmoe_file.read_model(model)
        frame = {t["name"]: t for t in config["layout"]["frame"]}["last_action"]
        cols = slice(frame["offset"], frame["offset"] + frame["size"])
        rng = np.random.default_rng(3)
        n, n_obs, n_act = 400, 527, 12
        obs = rng.normal(0, 1, (n, n_obs)).astype(np.float32)
        labels = obs[:, cols] * 2.0  # a copycat's dream
        episode = np.repeat(np.arange(40), 10).astype(np.float32)
        rec = np.concatenate([obs, labels, episode[:, None]], axis=1)
        with tempfile.TemporaryDirectory() as d:
            dump, out = os.path.join(d, "l.bin"), os.path.join(d, "blind.cmoe")
            LabelDumps.write(dump, b"CMOELBL1", [n_obs, n_act], rec)
            r = subprocess.run([sys.executable, os.path.join(here, "..", "fit_policy.py"), model, dump, out,
                                "--epochs", "1", "--batch", "64", "--ignore-last-action"],
                               capture_output=True, text=True)
            self.assertIn("wrote", r.stdout, r.stderr)
            self.assertRegex(r.stdout.splitlines()[0], r"^BLAS: [\w.-]+/lib\w*blas", "the fit names its BLAS")
            _, _, meta, fitted = cmoe_file.read_model(out)
        self.assertTrue(meta.get("fitted_ignoring_last_action"))
        names = ["gating_network.0.weight"] + [f"experts.{i}.actor.0.weight" for i in range(config["n_experts"])]
        for name in names:
            w, w0 = fitted[name].numpy(), start[name].numpy()
            self.assertTrue(np.all(w[:, cols] == 0), name)
            self.assertTrue(np.any(w0[:, cols] != 0), name)  # (they were not zero before)
            others = np.ones(w.shape[1], bool)
            others[cols] = False
            self.assertTrue(np.any(w[:, others] != w0[:, others]), name)


class FitPolicyBlas(unittest.TestCase):
    """fit_policy.blas_library on hand-written memory maps: libblas.so.3 is the one PyTorch's
    products resolve to, so it names that one even when OpenBLAS is mapped too (through
    liblapack), names OpenBLAS when it is the only one, and None when there is none."""

    LINE = "7f00000000-7f00001000 r-xp 00000000 fe:01 123 {}\n"

    def blas_of(self, paths):
        import fit_policy
        with tempfile.TemporaryDirectory() as d:
            maps = os.path.join(d, "maps")
            with open(maps, "w") as f:
                f.write("55d0000000-55d0001000 r--p 00000000 00:00 0 \n")  # (an anonymous mapping)
                f.writelines(self.LINE.format(p) for p in paths)
            return fit_policy.blas_library(maps)

    def test_names_the_blas_in_use(self):
        lib = "/usr/lib/x86_64-linux-gnu/"
        self.assertEqual(self.blas_of([lib + "openblas-serial/libopenblas-r0.3.21.so", lib + "blas/libblas.so.3.11.0",
                                       lib + "openblas-serial/liblapack.so.3"]), "blas/libblas.so.3.11.0")
        self.assertEqual(self.blas_of([lib + "openblas-pthread/libopenblasp-r0.3.21.so"]),
                         "openblas-pthread/libopenblasp-r0.3.21.so")
        self.assertIsNone(self.blas_of([lib + "libc.so.6", lib + "liblapack.so.3"]))
        import fit_policy
        with tempfile.TemporaryDirectory() as d:
            self.assertIsNone(fit_policy.blas_library(os.path.join(d, "no-maps")))


class FitPolicyContrastive(unittest.TestCase):
    """fit_policy.py --contrastive W: one minibatch of every training record and one epoch is one
    Adam step, whose first move is lr g / (|g| + eps) per entry; g, the gradient of mse + W times
    the twin's contrastive loss on those records, computed here, predicts every fitted entry of
    the gate (both terms reach it), the projectors and the prototypes (the contrastive term
    alone). Without the flag the projectors and prototypes are not moved."""

    def fit(self, extra):
        import numpy as np
        import cmoe_file
        here = os.path.dirname(os.path.abspath(__file__))
        model = os.path.join(here, "..", "..", "models", "cmoe_dagger_harness.cmoe")
        rng = np.random.default_rng(5)
        n, n_obs, n_act, episodes = 300, 527, 12, 30
        obs = rng.normal(0, 1, (n, n_obs)).astype(np.float32)
        labels = rng.normal(0, 1, (n, n_act)).astype(np.float32)
        episode = np.repeat(np.arange(episodes), n // episodes).astype(np.float32)
        rec = np.concatenate([obs, labels, episode[:, None]], axis=1)
        with tempfile.TemporaryDirectory() as d:
            dump, out = os.path.join(d, "l.bin"), os.path.join(d, "c.cmoe")
            LabelDumps.write(dump, b"CMOELBL1", [n_obs, n_act], rec)
            r = subprocess.run([sys.executable, os.path.join(here, "..", "fit_policy.py"), model, dump, out,
                                "--epochs", "1", "--batch", "100000", "--lr", "1e-3"] + extra,
                               capture_output=True, text=True)
            self.assertIn("wrote", r.stdout, r.stderr)
            fitted = cmoe_file.read_model(out)
        train = ~(np.random.default_rng(0).random(episodes) < 0.1)[episode.astype(int)]  # (fit_policy's hold-out)
        return model, obs[train], labels[train], fitted, r.stdout

    def test_one_step_follows_the_combined_gradient(self):
        import numpy as np
        import torch
        import cmoe_file
        import cmoe_twin
        weight = 0.5
        path, x, y, (_, _, meta, fitted), log = self.fit(["--contrastive", str(weight)])
        self.assertEqual(meta.get("fitted_contrastive_weight"), weight)
        self.assertIn("contrastive", log.splitlines()[-2])
        kind, config, _, start = cmoe_file.read_model(path)
        m = cmoe_twin.ActorCritic(config)
        m.load_state_dict({k: start[k] for k in m.state_dict()})
        X, Y = torch.tensor(x), torch.tensor(y)
        mse = ((m.act_mean(X)[0] - Y) ** 2).mean()
        c_loss, _ = cmoe_twin.contrastive_loss(m, X)  # (normalises the prototypes first, as the fit)
        m.zero_grad()
        (mse + weight * c_loss).backward()
        printed = float(log.splitlines()[-2].rsplit("contrastive ", 1)[1])  # (the epoch's one minibatch, before its step)
        self.assertAlmostEqual(printed, float(c_loss), places=4)
        checked = 0
        for name, p in m.named_parameters():
            top = name.split(".")[0]
            if top not in ("gating_network", "gate_projector", "terrain_projector", "prototypes"):
                continue
            g = p.grad.detach().numpy()
            big = np.abs(g) > 1e-5  # (where |g| is near Adam's eps the first move is not lr sign(g))
            expected = p.detach().numpy() - 1e-3 * g / (np.abs(g) + 1e-8)
            got = fitted[name].numpy()
            np.testing.assert_allclose(got[big], expected[big], rtol=0, atol=2e-6, err_msg=name)
            checked += int(big.sum())
        self.assertGreater(checked, 1000)

    def test_without_the_flag_the_projectors_stay(self):
        import numpy as np
        import cmoe_file
        path, _, _, (_, _, meta, fitted), _ = self.fit([])
        _, _, _, start = cmoe_file.read_model(path)
        self.assertNotIn("fitted_contrastive_weight", meta)
        for name in start:
            if name.split(".")[0] in ("gate_projector", "terrain_projector", "prototypes"):
                np.testing.assert_array_equal(fitted[name].numpy(), start[name].numpy(), err_msg=name)
        self.assertFalse(np.array_equal(fitted["gating_network.0.weight"].numpy(), start["gating_network.0.weight"].numpy()))

    def test_a_negative_weight_is_refused(self):
        here = os.path.dirname(os.path.abspath(__file__))
        r = subprocess.run([sys.executable, os.path.join(here, "..", "fit_policy.py"), "m.cmoe", "d.bin", "o.cmoe",
                            "--contrastive", "-1"], capture_output=True, text=True)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("--contrastive", r.stderr)


class DeriveVariant(unittest.TestCase):
    """derive_variant.py: a Vanilla MoE model from a CMoE model computes the CMoE model's actions
    with the terrain latent's first-layer weights set to zero; Base keeps the estimators and
    draws its actor by the seed; what cannot be derived is refused by name."""

    def source(self):
        import cmoe_file
        return cmoe_file.read_model(os.path.join(ROOT, "models", "cmoe_small_harness.cmoe"))

    def twin(self, config, sd):
        m = cmoe_twin.ActorCritic(config)
        m.load_state_dict(sd)
        return m

    def test_vanilla_acts_as_cmoe_blind_to_the_terrain_latent(self):
        import derive_variant
        kind, config, _, tensors = self.source()
        c, sd, report = derive_variant.derive(kind, config, tensors, "vanilla_moe", 0)
        self.assertEqual(report["fresh"], [])
        self.assertEqual(len(report["columns"]), 1 + config["n_experts"])
        self.assertNotIn("terrain_estimator", c)
        vanilla = self.twin(c, sd)
        cmoe = self.twin(config, {k: tensors[k] for k in cmoe_twin.ActorCritic(config).state_dict()})
        latent = {t["name"]: t for t in config["layout"]["policy_input"]}["terrain_latent"]
        with torch.no_grad():
            for net in [cmoe.gating_network] + [e.actor for e in cmoe.experts]:
                net[0].weight[:, latent["offset"]:latent["offset"] + latent["size"]] = 0
            obs = torch.randn(64, 527, generator=torch.Generator().manual_seed(1))
            a_v, w_v = vanilla.act_mean(obs)
            a_c, w_c = cmoe.act_mean(obs)
            self.assertGreater(float((w_c - cmoe_twin.ActorCritic(config).act_mean(obs)[1]).abs().max()), 0)
        torch.testing.assert_close(a_v, a_c, rtol=0, atol=1e-5)
        torch.testing.assert_close(w_v, w_c, rtol=0, atol=1e-6)
        self.assertFalse(torch.equal(a_v, self.twin(config, {k: tensors[k] for k in cmoe.state_dict()}).act_mean(obs)[0].detach()))

    def test_base_keeps_the_estimators_and_draws_its_actor_by_the_seed(self):
        import derive_variant
        kind, config, _, tensors = self.source()
        c, sd, report = derive_variant.derive(kind, config, tensors, "base", 3, [32, 16], [24])
        _, sd2, _ = derive_variant.derive(kind, config, tensors, "base", 3, [32, 16], [24])
        _, sd4, _ = derive_variant.derive(kind, config, tensors, "base", 4, [32, 16], [24])
        self.assertEqual(c["actor_hidden"], [32, 16])
        self.assertEqual(list(sd["actor.0.weight"].shape), [32, 157])
        self.assertEqual(list(sd["critic.0.weight"].shape), [24, 128])
        for name in sd:
            if name.startswith(("state_estimator.", "terrain_estimator.")):
                self.assertTrue(torch.equal(sd[name], tensors[name]), name)
            self.assertTrue(torch.equal(sd[name], sd2[name]), name)
        self.assertIn("actor.0.weight", report["fresh"])
        self.assertFalse(torch.equal(sd["actor.0.weight"], sd4["actor.0.weight"]))

    def test_the_file_is_written_and_refusals_are_named(self):
        import cmoe_file
        tool = os.path.join(ROOT, "tools", "derive_variant.py")
        model = os.path.join(ROOT, "models", "cmoe_small_harness.cmoe")
        with tempfile.TemporaryDirectory() as d:
            out, back = os.path.join(d, "v.cmoe"), os.path.join(d, "c.cmoe")
            r = subprocess.run([sys.executable, tool, model, out, "--variant", "vanilla_moe"], capture_output=True, text=True)
            self.assertEqual(r.returncode, 0, r.stderr)
            _, c, meta, _ = cmoe_file.read_model(out)
            self.assertEqual((c["variant"], meta["derived_from"]), ("vanilla_moe", "cmoe_small_harness.cmoe"))
            r = subprocess.run([sys.executable, tool, out, back, "--variant", "cmoe"], capture_output=True, text=True)
            self.assertEqual(r.returncode, 1)
            self.assertIn("no terrain estimator", r.stderr)
            self.assertFalse(os.path.exists(back))
            r = subprocess.run([sys.executable, tool, out, back, "--variant", "vanilla_moe"], capture_output=True, text=True)
            self.assertIn("already a vanilla_moe model", r.stderr)
            r = subprocess.run([sys.executable, tool, model, back, "--variant", "base", "--actor-hidden", "0,5"],
                               capture_output=True, text=True)
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("--actor-hidden", r.stderr)


class LabelDumps(unittest.TestCase):
    """fit_labels.load on hand-made dumps: the columns of each record where the header says."""

    @staticmethod
    def write(path, magic, sizes, records):
        import numpy as np
        with open(path, "wb") as f:
            f.write(magic)
            f.write(np.asarray(sizes, dtype=np.int32).tobytes())
            f.write(np.asarray(records, dtype=np.float32).tobytes())

    def test_hidden_columns_between_observation_and_labels(self):
        import numpy as np
        import fit_labels
        # 2 records: 3 observations, 2 hidden values, 4 labels, the episode index
        rec = [[1, 2, 3, 10, 11, 20, 21, 22, 23, 0], [4, 5, 6, 12, 13, 24, 25, 26, 27, 1]]
        with tempfile.TemporaryDirectory() as d:
            p2 = os.path.join(d, "h.bin")
            self.write(p2, b"CMOELBL2", [3, 4, 2], rec)
            obs, labels, episode, hidden = fit_labels.load(p2, with_hidden=True)
            np.testing.assert_array_equal(obs, [[1, 2, 3], [4, 5, 6]])
            np.testing.assert_array_equal(hidden, [[10, 11], [12, 13]])
            np.testing.assert_array_equal(labels, [[20, 21, 22, 23], [24, 25, 26, 27]])
            np.testing.assert_array_equal(episode, [0, 1])
            self.assertEqual(len(fit_labels.load(p2)), 3)  # fit_policy's reading: no hidden columns
            p1 = os.path.join(d, "v1.bin")
            self.write(p1, b"CMOELBL1", [3, 4], [r[:3] + r[5:] for r in rec])
            obs1, labels1, _, hidden1 = fit_labels.load(p1, with_hidden=True)
            np.testing.assert_array_equal(obs1, obs)
            np.testing.assert_array_equal(labels1, labels)
            self.assertEqual(hidden1.shape, (2, 0))

    def test_before_fall_marks_the_last_records_of_the_short_episodes(self):
        import numpy as np
        import fit_labels
        # episodes 0 (5 records: the time limit), 1 (3: a fall), 2 (1: a fall)
        episode = np.array([0, 0, 0, 0, 0, 1, 1, 1, 2])
        np.testing.assert_array_equal(fit_labels.before_fall(episode, 5, 2), [0, 0, 0, 0, 0, 0, 1, 1, 1])
        np.testing.assert_array_equal(fit_labels.before_fall(episode, 5, 0), [0] * 9)
        np.testing.assert_array_equal(fit_labels.before_fall(episode, 6, 1), [0, 0, 0, 0, 1, 0, 0, 1, 1])
        np.testing.assert_array_equal(fit_labels.before_fall(episode, 5, 10), [0, 0, 0, 0, 0, 1, 1, 1, 1])

    def test_fall_kinds_sort_the_short_episodes_by_their_last_records(self):
        import numpy as np
        import fit_labels
        # episodes 0 (4 records: the time limit), 1 (3: tipped forward, single support),
        # 2 (2: tipped 0.3 m sideways and 0.2 m back, double support), 3 (1: not tipped,
        # double support)
        episode = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 3])
        hidden = np.zeros((10, 24))
        hidden[0, 4] = 1.0  # within an episode that ran to the limit: not counted
        hidden[6, 4] = 0.15
        hidden[4:6, 2] = 1.0  # double support in 2 of 3 records: not over 80 %
        hidden[8, 4:6] = [-0.2, 0.3]
        hidden[7:9, 2] = 1.0
        hidden[9, 4] = 0.05
        hidden[9, 2] = 1.0
        self.assertEqual(fit_labels.fall_kinds(episode, hidden, 4, last=3),
                         {"tipped forward": 1, "tipped sideways in double support": 1, "not tipped in double support": 1})
        self.assertEqual(fit_labels.fall_kinds(episode, hidden, 1), {})
        hidden[8, 4:6] = [-0.3, 0.2]
        self.assertEqual(fit_labels.fall_kinds(episode, hidden, 5, last=3)["tipped back in double support"], 1)

    def test_truncated_and_mislabelled_dumps_are_refused(self):
        import fit_labels
        with tempfile.TemporaryDirectory() as d:
            p = os.path.join(d, "t.bin")
            self.write(p, b"CMOELBL2", [3, 4], [])  # the third size missing
            with self.assertRaises(SystemExit):
                fit_labels.load(p)
            self.write(p, b"CMOELBL2", [3, 4, 2], [[1, 2, 3, 4, 5, 6, 7, 8, 9]])  # a record one short
            with self.assertRaises(SystemExit):
                fit_labels.load(p)
            self.write(p, b"CMOELBL3", [3, 4, 2], [[0] * 10])
            with self.assertRaises(SystemExit):
                fit_labels.load(p)


if __name__ == "__main__":
    unittest.main(verbosity=1)
