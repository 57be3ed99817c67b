#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Generates tests/golden/precision.json: PyTorch's reduced-precision weight formats, the
reference for cmoe's bf16 and int8 layers (deploy/embedded_policy.hpp).

    /usr/bin/python3 tools/golden/make_precision_golden.py [output.json]

- "bf16": float32 bit patterns and the bits torch's float32 -> bfloat16 conversion gives them
  (round to nearest even): random values, ties, the largest values, subnormals, +-0, +-Inf.
- "linear_bf16": a Linear (13 -> 7, odd sizes) and y = x W_bf16^T + b in float64, W_bf16 the
  weights through bfloat16 and back.
- "linear_int8": the same layer quantised per output row (scale = max |W_row| / 127, codes
  round(W / scale) clamped to +-127, torch.round: half to even) and y = x (scale q)^T + b in
  float64.
Tensors are {"shape": [...], "data": [...]}, row-major (torch) order; a batch (B, n) is the
(n x B) column-major matrix of the C++ side.
"""
import json
import os
import struct
import sys

import torch

torch.manual_seed(20261214)


def t(x):
    x = x.detach().to(torch.float64).contiguous()
    return {"shape": list(x.shape), "data": [float(v) for v in x.flatten().tolist()]}


def bits32(x):
    return [struct.unpack("<I", struct.pack("<f", float(v)))[0] for v in x.tolist()]


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(__file__), "..", "..", "tests", "golden", "precision.json")
    g = {"generator": "tools/golden/make_precision_golden.py", "torch_version": torch.__version__}

    # bf16 rounding
    vals = [torch.randn(200) * 10.0 ** torch.randint(-6, 6, (200,)).float()]
    specials = []
    for base in (1.0, -3.0, 1e-20, 6.5e4):  # exact ties and their neighbours: 1 + k 2^-8 (+- half an ulp)
        for k in range(4):
            b = base * (1.0 + k / 128.0)
            for d in (-1, 0, 1):
                specials.append(struct.unpack("<f", struct.pack("<I", (struct.unpack("<I", struct.pack("<f", b))[0]
                                                                     + 0x8000 + d) & 0xffffffff))[0])
    specials += [0.0, -0.0, 1e-40, -1e-42, 3.4e38, -3.4e38, float("inf"), float("-inf"), 1.0, -1.0]
    vals.append(torch.tensor(specials, dtype=torch.float32))
    x = torch.cat(vals).to(torch.float32)
    b16 = (x.to(torch.bfloat16).view(torch.int16).to(torch.int32) & 0xffff).tolist()
    g["bf16"] = {"float_bits": bits32(x), "bf16_bits": b16}

    # a layer of odd sizes in both formats
    lin = torch.nn.Linear(13, 7)
    with torch.no_grad():
        lin.weight[3].zero_()  # a zero row (int8: scale 1, codes 0)
    W = lin.weight.detach()
    bias = lin.bias.detach()
    xb = torch.randn(3, 13)
    Wb = W.to(torch.bfloat16).to(torch.float32)
    yb = xb.double() @ Wb.double().T + bias.double()
    g["linear_bf16"] = {"W": t(W), "b": t(bias), "x": t(xb), "y": t(yb)}
    amax = W.abs().amax(dim=1)
    scale = torch.where(amax > 0, amax / 127.0, torch.ones_like(amax))
    q = torch.round(W / scale[:, None]).clamp(-127, 127)
    yq = xb.double() @ (q.double() * scale.double()[:, None]).T + bias.double()
    g["linear_int8"] = {"W": t(W), "b": t(bias), "x": t(xb), "scale": t(scale), "q": t(q), "y": t(yq)}

    with open(out_path, "w") as f:
        json.dump(g, f, indent=1)
        f.write("\n")
    print("wrote", os.path.normpath(out_path))


if __name__ == "__main__":
    main()
