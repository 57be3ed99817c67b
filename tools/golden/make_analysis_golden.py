#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Generates tests/golden/analysis.json: the specialisation metrics of synthetic gate
activations, computed by scikit-learn and SciPy (Debian's python3-sklearn):

    /usr/bin/python3 tools/golden/make_analysis_golden.py [output.json]

Each case holds its inputs (n_experts, labels, weights as float32 values, sample after sample)
and what the libraries give for them:
    silhouette     sklearn.metrics.silhouette_score(weights, labels), Euclidean
    nmi            sklearn.metrics.normalized_mutual_info_score(labels, argmax expert)
    label_mean     per label present, its mean gate vector
    js             scipy.spatial.distance.jensenshannon(mean_a, mean_b, base=2) ** 2, per pair
    mean_entropy   per label, the mean of scipy.stats.entropy(sample) / ln N
    entropy_of_mean per label, scipy.stats.entropy(label_mean) / ln N

clustered   4 labels x 60 samples, 5 experts: each label's gates drawn from a Dirichlet that
            puts most weight on its own expert (the specialised mixture of the paper's claim)
uniform     the same labels, gates near uniform and independent of the label (a vanilla
            mixture's, as the paper describes it)
shared      4 labels whose gates are drawn from one Dirichlet with a dominant expert: one
            expert does everything
small       9 samples, 3 labels one of which has a single sample, 3 experts (the silhouette's
            singleton rule)
"""
import json
import math
import sys

import numpy as np
from scipy.spatial.distance import jensenshannon
from scipy.stats import entropy
from sklearn.metrics import normalized_mutual_info_score, silhouette_score


def case(name, n_experts, labels, weights):
    w = np.asarray(weights, dtype=np.float32).astype(np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    dominant = np.argmax(w, axis=1)
    present = sorted(set(labels.tolist()))
    means = [w[labels == l].mean(axis=0) for l in present]
    ln = math.log(n_experts)
    out = {
        "name": name,
        "n_experts": n_experts,
        "n_labels": int(labels.max()) + 1,
        "labels": labels.tolist(),
        "weights": [float(v) for v in w.flatten()],
        "silhouette": float(silhouette_score(w, labels, metric="euclidean")),
        "nmi": float(normalized_mutual_info_score(labels, dominant)),
        "label_mean": [[float(v) for v in m] for m in means],
        "js": [[float(jensenshannon(a, b, base=2) ** 2) for b in means] for a in means],
        "mean_entropy": [float(np.mean([entropy(s) for s in w[labels == l]]) / ln) for l in present],
        "entropy_of_mean": [float(entropy(m) / ln) for m in means],
    }
    return out


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else "tests/golden/analysis.json"
    rng = np.random.default_rng(12)
    cases = []
    n, L, per = 5, 4, 60
    labels = np.repeat(np.arange(L), per)
    alpha = np.full((L, n), 0.4)
    for l in range(L):
        alpha[l, l] = 12.0
    w = np.stack([rng.dirichlet(alpha[l]) for l in labels])
    cases.append(case("clustered", n, labels, w))
    w = np.stack([rng.dirichlet(np.full(n, 200.0)) for _ in labels])
    cases.append(case("uniform", n, labels, w))
    a = np.full(n, 0.5)
    a[2] = 20.0
    w = np.stack([rng.dirichlet(a) for _ in labels])
    cases.append(case("shared", n, labels, w))
    small_labels = [0, 0, 0, 1, 1, 1, 1, 2, 0]
    w = np.stack([rng.dirichlet(np.ones(3)) for _ in small_labels])
    cases.append(case("small", 3, small_labels, w))
    with open(path, "w") as f:
        json.dump({"generator": "tools/golden/make_analysis_golden.py", "cases": cases}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
