# SPDX-License-Identifier: BSD-3-Clause
"""Reading and writing cmoe model files from Python (no dependency beyond the standard library
and torch for tensors). JSON text (.json) or MessagePack (any other extension; a minimal
encoder and decoder live here so that python3-msgpack is not needed).

A file: {"format": "cmoe.model", "version": 1, "kind": ..., "config": ..., "metadata": ...,
"tensors": {name: {"dtype": "float32", "shape": [...], "data": [...] or raw bytes}}}
with data in row-major order.
"""
import json
import struct

FORMAT = "cmoe.model"
VERSION = 1


# ---- MessagePack, the subset cmoe files use ----
def _pack(obj, out):
    if obj is None:
        out.append(0xC0)
    elif obj is True:
        out.append(0xC3)
    elif obj is False:
        out.append(0xC2)
    elif isinstance(obj, int):
        if 0 <= obj < 128:
            out.append(obj)
        elif -32 <= obj < 0:
            out.append(obj & 0xFF)
        elif 0 <= obj < 2 ** 64:
            out += b"\xcf" + struct.pack(">Q", obj)
        elif -2 ** 63 <= obj < 0:
            out += b"\xd3" + struct.pack(">q", obj)
        else:
            raise ValueError("integer out of range")
    elif isinstance(obj, float):
        out += b"\xcb" + struct.pack(">d", obj)
    elif isinstance(obj, str):
        b = obj.encode("utf-8")
        n = len(b)
        if n < 32:
            out.append(0xA0 | n)
        elif n < 2 ** 8:
            out += b"\xd9" + struct.pack(">B", n)
        elif n < 2 ** 16:
            out += b"\xda" + struct.pack(">H", n)
        else:
            out += b"\xdb" + struct.pack(">I", n)
        out += b
    elif isinstance(obj, (bytes, bytearray)):
        n = len(obj)
        if n < 2 ** 8:
            out += b"\xc4" + struct.pack(">B", n)
        elif n < 2 ** 16:
            out += b"\xc5" + struct.pack(">H", n)
        else:
            out += b"\xc6" + struct.pack(">I", n)
        out += obj
    elif isinstance(obj, (list, tuple)):
        n = len(obj)
        if n < 16:
            out.append(0x90 | n)
        elif n < 2 ** 16:
            out += b"\xdc" + struct.pack(">H", n)
        else:
            out += b"\xdd" + struct.pack(">I", n)
        for v in obj:
            _pack(v, out)
    elif isinstance(obj, dict):
        n = len(obj)
        if n < 16:
            out.append(0x80 | n)
        elif n < 2 ** 16:
            out += b"\xde" + struct.pack(">H", n)
        else:
            out += b"\xdf" + struct.pack(">I", n)
        for k, v in obj.items():
            _pack(str(k), out)
            _pack(v, out)
    else:
        raise TypeError("cannot encode %r" % type(obj))


def msgpack_dumps(obj):
    out = bytearray()
    _pack(obj, out)
    return bytes(out)


def msgpack_loads(data):
    pos = 0

    def take(n):
        nonlocal pos
        if pos + n > len(data):
            raise ValueError("truncated MessagePack")
        b = data[pos:pos + n]
        pos += n
        return b

    def read():
        b = take(1)[0]
        if b <= 0x7F:
            return b
        if b >= 0xE0:
            return b - 256
        if 0xA0 <= b <= 0xBF:
            return take(b & 0x1F).decode("utf-8")
        if 0x90 <= b <= 0x9F:
            return [read() for _ in range(b & 0x0F)]
        if 0x80 <= b <= 0x8F:
            return {read(): read() for _ in range(b & 0x0F)}
        fixed = {0xC0: None, 0xC2: False, 0xC3: True}
        if b in fixed:
            return fixed[b]
        sizes = {0xC4: ">B", 0xC5: ">H", 0xC6: ">I"}
        if b in sizes:
            n = struct.unpack(sizes[b], take(struct.calcsize(sizes[b])))[0]
            return bytes(take(n))
        strs = {0xD9: ">B", 0xDA: ">H", 0xDB: ">I"}
        if b in strs:
            n = struct.unpack(strs[b], take(struct.calcsize(strs[b])))[0]
            return take(n).decode("utf-8")
        nums = {0xCA: ">f", 0xCB: ">d", 0xCC: ">B", 0xCD: ">H", 0xCE: ">I", 0xCF: ">Q",
                0xD0: ">b", 0xD1: ">h", 0xD2: ">i", 0xD3: ">q"}
        if b in nums:
            return struct.unpack(nums[b], take(struct.calcsize(nums[b])))[0]
        arrs = {0xDC: ">H", 0xDD: ">I"}
        if b in arrs:
            n = struct.unpack(arrs[b], take(struct.calcsize(arrs[b])))[0]
            return [read() for _ in range(n)]
        maps = {0xDE: ">H", 0xDF: ">I"}
        if b in maps:
            n = struct.unpack(maps[b], take(struct.calcsize(maps[b])))[0]
            return {read(): read() for _ in range(n)}
        raise ValueError("unsupported MessagePack byte 0x%02x" % b)

    obj = read()
    if pos != len(data):
        raise ValueError("trailing bytes after the MessagePack document")
    return obj


# ---- model files ----
def write_model(path, kind, config, tensors, metadata=None):
    """tensors: ordered dict name -> torch tensor (written as float32)."""
    import torch

    binary = not path.endswith(".json")
    ts = {}
    for name, t in tensors.items():
        t = t.detach().to(torch.float32).contiguous().cpu()
        if not torch.isfinite(t).all():
            raise ValueError("tensor %s holds NaN or Inf" % name)
        entry = {"dtype": "float32", "shape": list(t.shape)}
        if binary:
            entry["data"] = t.numpy().astype("<f4").tobytes()
        else:
            entry["data"] = [float(v) for v in t.flatten().tolist()]
        ts[name] = entry
    doc = {"format": FORMAT, "version": VERSION, "kind": kind, "config": config}
    if metadata:
        doc["metadata"] = metadata
    doc["tensors"] = ts
    if binary:
        with open(path, "wb") as f:
            f.write(msgpack_dumps(doc))
    else:
        with open(path, "w") as f:
            json.dump(doc, f)


def read_model(path):
    """Returns (kind, config, metadata, {name: torch tensor})."""
    import numpy as np
    import torch

    with open(path, "rb") as f:
        raw = f.read()
    doc = json.loads(raw) if raw.lstrip()[:1] == b"{" else msgpack_loads(raw)
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise ValueError("%s is not a cmoe model file of version %d" % (path, VERSION))
    out = {}
    for name, e in doc["tensors"].items():
        dt = {"float32": "<f4", "float64": "<f8"}[e["dtype"]]
        data = e["data"]
        arr = np.frombuffer(data, dtype=dt) if isinstance(data, (bytes, bytearray)) else np.array(data, dtype=dt)
        out[name] = torch.from_numpy(arr.astype(np.float32).copy()).reshape(e["shape"])
    return doc["kind"], doc["config"], doc.get("metadata", {}), out
