"""What a fresh rank head can get out of a trained VIN's encoder, with and without more context.

Usage: python experiments/head_probe.py DATASET [--weights weights/vin.safetensors] [--epochs 10]
       [--seed 0] [--stage-weight 3=3,4=3,5=3]

The encoder of member 0 of ``--weights`` is frozen. From it, for every candidate of the dataset,
the script takes one of these inputs and fits a fresh head (the VIN's 3-layer MLP of 256 and
CORAL layer, the weights' label binning, AdamW at 1e-3 with cosine annealing, one batch per
(mesh, stage), the stage weights) on the training split, then prints per capture stage (views
before the decision) the mean share of the best RRI that its top choice gets on the validation
split, the figure the greedy policy lives by:

- ``V_view``: the encoder's 256-vector with F_empty and F_base, what the VIN's own MLP reads;
- ``V_view + decision context``: the same, next to its difference from the mean over the
  decision's candidates (a DeepSets-style context: a candidate judged against the others);
- ``pre-pool map``: the encoder's last feature map before its global average pool, flattened
  (where in the view the features are), with F_empty and F_base;
- ``input pooled to 8x8``: the normalised input grid average-pooled to 8 x 8 cells, no encoder;
- ``V_view, fitted on the validation split``: the first head fitted on the very decisions it is
  scored on (in sample: what the representation can separate at all).

The first row is the weights themselves (their whole ensemble) on the same decisions. Exit 2
with one line for a missing dataset or weights file or a bad ``--stage-weight``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def representations(net, group: dict) -> dict[str, np.ndarray]:
    """The probe inputs of one (mesh, stage) group (``grid`` (B, C, G, G), ``empty`` (B, 2),
    ``base`` (B,)) from the VIN ``net``: name -> (B, D) float32."""
    import torch

    with torch.no_grad():
        x = net.normalise(torch.as_tensor(group["grid"].astype(np.float32)))
        pre = net.encoder[:-4](x)  # (B, hidden, G/8, G/8): the encoder up to its global pool
        view = net.encoder[-4:](pre)  # (B, embed): pool, flatten, linear, ReLU
        raw = torch.nn.functional.adaptive_avg_pool2d(x, 8).flatten(1)
        tail = net.side_inputs(torch.as_tensor(group["empty"]), torch.as_tensor(group["base"].astype(np.float32)))
        cat = lambda a: torch.cat([a, tail], dim=1).numpy()  # noqa: E731
        return {"view": cat(view), "pre": cat(pre.flatten(1)), "raw": cat(raw)}


def fit_head(groups: list[dict], key: str, context: bool, classes: int, epochs: int, seed: int, stage_weights: dict[int, float]):
    """A fresh MLP + CORAL head on ``groups``' input ``key`` ((B, D) float32 each, with ``label``
    (B,) int64 and ``base``); ``context`` appends each row's difference from its group's mean."""
    import torch
    from torch import nn

    from nbvplan.model import coral_loss

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    width = groups[0][key].shape[1] * (2 if context else 1)
    mlp = nn.Sequential(nn.Linear(width, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 1))
    bias = nn.Parameter(torch.arange(classes - 1, 0, -1, dtype=torch.float32) / (classes - 1))

    def head(x):
        if context:
            x = torch.cat([x, x - x.mean(dim=0, keepdim=True)], dim=1)
        return mlp(x) + bias

    opt = torch.optim.AdamW([*mlp.parameters(), bias], lr=1e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs * len(groups))
    for _ in range(epochs):
        for i in rng.permutation(len(groups)):
            g = groups[i]
            loss = coral_loss(head(torch.as_tensor(g[key])), torch.as_tensor(g["label"])) * stage_weights.get(int(g["base"][0]), 1.0)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    return head


def best_share(score, groups: list[dict]) -> dict[int, float]:
    """Per stage, the mean over ``groups`` with a positive best RRI of the RRI of the top-scored
    candidate over the best (``score(group)`` -> (B,) scores); key -1 holds the mean over all."""
    by: dict[int, list[float]] = {}
    for g in groups:
        if g["rri"].max() > 0:
            by.setdefault(int(g["base"][0]), []).append(float(g["rri"][int(np.argmax(score(g)))] / g["rri"].max()))
    out = {s: float(np.mean(v)) for s, v in sorted(by.items())}
    out[-1] = float(np.mean([x for v in by.values() for x in v]))
    return out


def main(argv: list[str] | None = None) -> int:
    import torch

    from lab import dataset_groups

    from nbvplan.cli.train import parse_stage_weights
    from nbvplan.dataset import LabelBinning
    from nbvplan.errors import NbvplanError
    from nbvplan.model import expected_rank, load_weights, networks, score_features

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--weights", type=Path, default=Path("weights/vin.safetensors"))
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stage-weight", default="3=3,4=3,5=3", help="STAGE=W,... as train fit's")
    args = ap.parse_args(argv)
    try:
        weights = dict(parse_stage_weights(args.stage_weight))
        bundle = load_weights(args.weights)
        split = {s: dataset_groups([args.dataset], s) for s in ("train", "val")}
    except NbvplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not split["train"] or not split["val"]:
        print(f"error: dataset '{args.dataset}' needs both a training and a validation split", file=sys.stderr)
        return 2
    net = networks(bundle.model)[0]
    net.eval()
    bundle.model.eval()
    binning = LabelBinning.from_dict(bundle.meta["labels"])
    classes = bundle.config.classes

    def shipped(g):  # a group is one decision: one stage
        return score_features(bundle, g["grid"].astype(np.float32), g["empty"], float(g["base"][0]))

    rows = [("the weights themselves", best_share(shipped, split["val"]))]
    for groups in split.values():
        for g in groups:
            g |= representations(net, g)
            g["label"] = binning.labels(g["rri"], g["base"])
            del g["grid"]
    probes = [
        ("V_view", "view", False, split["train"]),
        ("V_view + decision context", "view", True, split["train"]),
        ("pre-pool map", "pre", False, split["train"]),
        ("input pooled to 8x8", "raw", False, split["train"]),
        ("V_view, fitted on the validation split", "view", False, split["val"]),
    ]
    for name, key, context, train in probes:
        head = fit_head(train, key, context, classes, args.epochs, args.seed, weights)
        with torch.no_grad():
            rows.append((name, best_share(lambda g: expected_rank(head(torch.as_tensor(g[key]))).numpy(), split["val"])))
        print(f"# {name}: done", file=sys.stderr, flush=True)
    stages = [s for s in rows[0][1] if s >= 0]
    print(f"# share of the best RRI on the {len(split['val'])} validation decisions of {args.dataset}; heads on member 0 of {args.weights}, {args.epochs} epochs, seed {args.seed}")
    print("| input of the head | " + " | ".join(str(s) for s in stages) + " | all |")
    print("|---|" + "---:|" * (len(stages) + 1))
    for name, share in rows:
        print(f"| {name} | " + " | ".join(f"{share[s]:.3f}" for s in stages) + f" | {share[-1]:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
