# SPDX-License-Identifier: BSD-3-Clause
"""Deterministic pseudo-random weights addressed by tensor name and element index, computed the
same way here and in tests/support/hashed_weights.hpp, so that a fixture can name its weights by
a rule instead of storing millions of numbers.

For tensor `name` with row-major flat index k (k = 0, 1, ...):
    key = FNV-1a-64(name)
    z   = key + (k + 1) * 0x9E3779B97F4A7C15            (mod 2^64)
    z   = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9
    z   = (z ^ (z >> 27)) * 0x94D049BB133111EB
    z   = z ^ (z >> 31)
    u   = (z >> 11) * 2^-53                              in [0, 1)
value: names ending in "std": 0.4 + 0.8 u; rank-2 tensors: (2u - 1) / sqrt(cols);
rank-1 tensors: 0.2 (2u - 1). Computed in double, then rounded to float32.
"""
import math

import numpy as np
import torch

M64 = (1 << 64) - 1


def fnv1a64(name):
    h = 0xCBF29CE484222325
    for b in name.encode("utf-8"):
        h ^= b
        h = (h * 0x100000001B3) & M64
    return h


def uniform(name, n):
    key = np.uint64(fnv1a64(name))
    k = np.arange(1, n + 1, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = key + k * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * 2.0 ** -53


def tensor(name, shape):
    n = int(np.prod(shape)) if len(shape) else 1
    u = uniform(name, n)
    if name.endswith("std"):
        v = 0.4 + 0.8 * u
    elif len(shape) == 2:
        v = (2.0 * u - 1.0) / math.sqrt(shape[1])
    else:
        v = 0.2 * (2.0 * u - 1.0)
    return torch.from_numpy(v.astype(np.float32)).reshape(shape)


def fill_module(module):
    """Overwrites every parameter of a torch module by the rule above."""
    sd = module.state_dict()
    with torch.no_grad():
        for name, t in sd.items():
            t.copy_(tensor(name, list(t.shape)))
    return module
