"""Stack the members of several VIN weights files into one ensemble file.

Usage: python experiments/stack_weights.py A.safetensors B.safetensors [...] --out AB.safetensors [--stages ';2'] [--force]

``nbvplan train fit --add-to W`` fits new members and adds them to the weights ``W`` in one step
(the members after W's take the seeds that follow W's; here each source keeps its own).

Every source must have the same network sizes (input channels too: 13-channel VINs, fitted with the
free-space maps of ``experiments/free_space.py``, stack among themselves) and feature settings (each
member keeps its own input normalisation, so members fitted on different datasets stack too). The ensemble's score is the mean
expected rank over all its members: a source of two members weighs twice one of one. The JSON beside
the output is the first source's with ``model.members`` set to the total, plus ``stacked_from``
(each source's path, :func:`lab.weights_sha256` and member count); its validation figures are the first source's, not
the ensemble's. ``--stages`` gives, per source and separated by ``;``, the capture stages its
members alone decide (``model.member_stages``; empty: every other stage, or, for a source that
has member stages of its own, those), e.g. ``';2'`` for a general VIN and one fitted on the
decisions at 2 views captured. Exit 2 with one line for a missing or mismatched source or an existing output.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path


def stack(sources: list[Path], out: Path, stages: list[tuple[int, ...]] | None = None) -> int:
    """Write the ensemble of ``sources``' members to ``out``; returns its member count.

    Raises :class:`nbvplan.errors.InputError` for a source that does not load or does not match the first."""
    import torch

    from lab import load_any_weights, weights_sha256

    from nbvplan.errors import InputError
    from nbvplan.model import VINBundle, build_model, networks, save_weights

    bundles = [load_any_weights(p, torch.device("cpu")) for p in sources]
    first = bundles[0]
    shape = dataclasses.replace(first.config, members=1, member_stages=())
    for p, b in zip(sources, bundles):
        if dataclasses.replace(b.config, members=1, member_stages=()) != shape or b.features != first.features:
            raise InputError(f"'{p}' has other network sizes or feature settings than '{sources[0]}'; stack weights of one kind")
    members = [net for b in bundles for net in networks(b.model)]
    own = []
    for b, part in zip(bundles, stages or [()] * len(bundles)):
        kept = b.config.member_stages or ((),) * b.config.members
        own += [part or mine for mine in kept]
    cfg = dataclasses.replace(first.config, members=len(members), member_stages=tuple(own) if any(own) else ())
    model = build_model(cfg)
    for dst, src in zip(networks(model), members):
        dst.load_state_dict(src.state_dict(), strict=True)
    meta = dict(first.meta)
    meta["stacked_from"] = [{"path": str(p), "sha256": weights_sha256(p), "members": b.config.members} for p, b in zip(sources, bundles)]
    save_weights(VINBundle(model, cfg, first.features, meta), out)
    return len(members)


def main(argv: list[str] | None = None) -> int:
    from nbvplan.errors import InputError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sources", type=Path, nargs="+")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stages", help="per source, ';'-separated, the stages its members alone decide, e.g. ';2'")
    ap.add_argument("--force", action="store_true", help="overwrite an existing output")
    args = ap.parse_args(argv)
    stages = None
    if args.stages is not None:
        try:
            stages = [tuple(int(x) for x in part.split(",") if x.strip()) for part in args.stages.split(";")]
        except ValueError:
            stages = []
        if len(stages) != len(args.sources):
            print(f"error: --stages '{args.stages}' must give one ';'-separated part per source ({len(args.sources)}), e.g. ';2'", file=sys.stderr)
            return 2
    if args.out.exists() and not args.force:
        print(f"error: '{args.out}' exists; pass --force to overwrite it or give another --out", file=sys.stderr)
        return 2
    try:
        n = stack(args.sources, args.out, stages)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{n} members -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
