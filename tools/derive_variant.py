#!/usr/bin/python3
# SPDX-License-Identifier: BSD-3-Clause
"""Makes a model of another variant (Vanilla MoE or Base) from a model file, keeping every part
the two networks share, so that variants compared from the same start differ only in what
their architectures do not share.

  /usr/bin/python3 tools/derive_variant.py MODEL OUT --variant vanilla_moe|base|cmoe
                                           [--actor-hidden W,W,...] [--critic-hidden W,W,...]
                                           [--seed S]

The new network is built by the PyTorch twin (cmoe_twin) from MODEL's config with the variant
changed (Vanilla MoE: no terrain estimator and no contrastive head; Base: one actor and one
critic, no gate, of the widths given, by default the ones `cmoe_train --size small` gives Base,
256,192,96 and 256,128,64; CMoE: the contrastive head of the authors' sizes), drawn with
torch.manual_seed(S), and then:

- every tensor of the same name and shape is copied (the estimators, the experts' critics and
  action std, the policy's std);
- the first layers of the gate and of the experts' actors, whose input is the policy input,
  have their columns copied term by term (by the layout's names): Vanilla MoE's policy input is
  CMoE's without the terrain latent, so a Vanilla MoE model derived from a CMoE model computes
  what the CMoE model computes with the terrain latent's weights set to zero;
- everything else keeps its fresh draw, and is listed.

The new variant's policy input must be made of terms the source has (CMoE from Vanilla MoE
would need a terrain estimator that does not exist: refused). Exit status 0 with the model
written, 1 for a refused input, 77 without torch.
"""
import argparse
import copy
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "python"))

VARIANTS = ("cmoe", "vanilla_moe", "base")
SMALL_BASE = ([256, 192, 96], [256, 128, 64])  # (cmoe_train's small_config for Base)
CONTRASTIVE = {"gate_projector_hidden": [128, 64], "terrain_projector_hidden": [128, 64],
               "n_embedding": 16, "n_prototypes": 32}


def widths(text):
    try:
        w = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a list of widths like 256,192,96")
    if not w or len(w) > 16 or any(v < 1 or v > 65536 for v in w):
        raise argparse.ArgumentTypeError(f"'{text}': 1 to 16 widths, each 1 to 65536")
    return w


def derived_config(source, variant, actor_hidden, critic_hidden):
    """MODEL's config with the variant changed (the layout recomputed)."""
    import cmoe_twin

    c = copy.deepcopy(source)
    c["variant"] = variant
    if variant == "vanilla_moe":
        c.pop("terrain_estimator", None)
        c.pop("contrastive", None)
    if variant == "cmoe":
        c.setdefault("contrastive", copy.deepcopy(CONTRASTIVE))
    if variant == "base":
        c.pop("gate_hidden", None)
        c.pop("contrastive", None)
        c["n_experts"] = 1
        c["actor_hidden"], c["critic_hidden"] = actor_hidden, critic_hidden
    elif source["variant"] == "base":
        raise ValueError("a mixture from a Base model: its gate and experts' widths are not in the file")
    c.pop("layout", None)
    c["layout"] = cmoe_twin.layout(c)
    return c


def derive(kind, config, tensors, variant, seed, actor_hidden=SMALL_BASE[0], critic_hidden=SMALL_BASE[1]):
    """Returns (new config, state dict, {"copied": [...], "columns": [...], "fresh": [...]})."""
    import torch
    import cmoe_twin

    if kind != "cmoe_actor_critic":
        raise ValueError(f"a model of kind {kind}, not cmoe_actor_critic")
    if config.get("variant") not in VARIANTS:
        raise ValueError(f"variant {config.get('variant')!r} is not one of {', '.join(VARIANTS)}")
    if variant == config["variant"]:
        raise ValueError(f"the model is already a {variant} model")
    source = cmoe_twin.ActorCritic(config)
    sd_source = source.state_dict()
    bad = [k for k in sd_source if k not in tensors or tensors[k].shape != sd_source[k].shape]
    if bad:
        raise ValueError(f"its tensors do not match its config's network ({bad[0]})")
    if variant != "vanilla_moe" and "terrain_estimator" not in config:
        raise ValueError(f"a {variant} model's policy input has the terrain latent, and the source has no terrain estimator")
    c = derived_config(config, variant, actor_hidden, critic_hidden)
    src_terms = {t["name"]: t for t in config["layout"]["policy_input"]}
    dst_terms = c["layout"]["policy_input"]
    missing = [t["name"] for t in dst_terms if t["name"] not in src_terms]
    if missing:
        raise ValueError(f"a {variant} model's policy input has {', '.join(missing)}, which the source has not")
    torch.manual_seed(seed)
    sd = cmoe_twin.ActorCritic(c).state_dict()
    firsts = {"gating_network.0.weight"} | {f"experts.{i}.actor.0.weight" for i in range(c["n_experts"])}
    report = {"copied": [], "columns": [], "fresh": []}
    for name, t in sd.items():
        if name in tensors and tensors[name].shape == t.shape:
            t.copy_(tensors[name])
            report["copied"].append(name)
        elif name in firsts and name in tensors and tensors[name].shape[0] == t.shape[0]:
            for term in dst_terms:
                s = src_terms[term["name"]]
                if s["size"] != term["size"]:
                    raise ValueError(f"the policy input's {term['name']} has {s['size']} entries in the source, {term['size']} here")
                t[:, term["offset"]:term["offset"] + term["size"]] = tensors[name][:, s["offset"]:s["offset"] + s["size"]]
            report["columns"].append(name)
        else:
            report["fresh"].append(name)
    return c, sd, report


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("out")
    ap.add_argument("--variant", required=True, choices=VARIANTS)
    ap.add_argument("--actor-hidden", type=widths, default=SMALL_BASE[0])
    ap.add_argument("--critic-hidden", type=widths, default=SMALL_BASE[1])
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    try:
        import torch  # noqa: F401
    except ImportError:
        print("derive_variant.py: torch is not importable (python3-torch)")
        return 77
    import cmoe_file

    try:
        kind, config, meta, tensors = cmoe_file.read_model(a.model)
        c, sd, report = derive(kind, config, tensors, a.variant, a.seed, a.actor_hidden, a.critic_hidden)
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"derive_variant.py: {a.model}: {e}", file=sys.stderr)
        return 1
    n = {k: len(v) for k, v in report.items()}
    print(f"{a.model} ({config['variant']}) -> {a.out} ({a.variant}): {n['copied']} tensors copied, "
          f"{n['columns']} first layers copied by the policy input's terms, {n['fresh']} drawn with seed {a.seed}")
    for name in report["fresh"]:
        print(f"  drawn: {name} {list(sd[name].shape)}")
    meta = {"derived_from": os.path.basename(a.model), "derived_from_variant": config["variant"],
            "derived_by": "tools/derive_variant.py", "derived_seed": a.seed}
    cmoe_file.write_model(a.out, kind, c, sd, meta)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
