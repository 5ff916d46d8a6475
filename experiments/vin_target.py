"""Check an ``evaluate`` run against the VIN quality target: VIN <= 0.8 x Cov-NBV at 4 to 6 views,
and no worse than the better of Cov-NBV and random at 10 and 20 views, overall and per category.

Usage: python experiments/vin_target.py runs/validation [--bounds runs/bounds.json ...] [--vin-from RUN ...]
           [--merge RUN ...] [--category OLD=NEW ...] [--only LIST ...] [--skip LIST ...] [--bootstrap 10000]

Prints the mean Chamfer distance (cm) per policy, VIN / coverage per category, the greedy oracle /
coverage where the run has the oracle, VIN / coverage for each seed alone where the run has
several (the spread a single-seed figure carries), one line per target point (met or missed, by
how much), and, with ``--bounds`` (the JSON of
``experiments/chamfer_bounds.py --out`` on the same meshes, one seed), what the target asks: at 4
views against the best 4-view plan of all, at 5 and 6 views against what completeness can still
give when every candidate is captured, and (bounds made with ``--lookahead``) the greedy and the
two-step lookahead oracle over coverage; all against the run's figures for that seed alone where
the run has several. With a bounds file for every seed of the run, also the target on the means
over all seeds (the target's own figures) against the mean of the best 4-view plans. With
``--bootstrap N``, VIN / coverage at 4 to 6 views with a 95 % interval from N resamples of the
meshes (each keeps its seeds; the overall figure resamples within each category), and the share of
resamples at or below 0.8: how much the verdict on 30 meshes owes to which meshes were drawn. The
README's and docs/vin-experiments.md's VIN tables are this script's output.

``--merge RUN`` counts another run of other meshes with the same seeds as part of this one (the
policies and views the runs have in common), e.g. a second set of held-out meshes;
``--category val_houses=houses --category test_houses=houses`` then counts both sets' houses as
one category.

``--vin-from RUN`` takes VIN's plans from another run (``evaluate --policies vin`` of the same
meshes and seeds, e.g. with other ``--weights`` or ``--vin-mirror``, often to fewer views) and the
other policies' from the main run, whose plans do not depend on VIN: the figures are those of one
run with all of them, up to the views both runs have. Repeated, the runs' plans count together,
and they replace VIN's plans of the merged runs too, e.g. the 90 meshes of three sets with one
other VIN: ``runs/test20 --merge runs/val6 --merge runs/test3_20 --vin-from runs/test20_x
--vin-from runs/val6_x --vin-from runs/test3_20_x``.

``--only LIST`` keeps the plans of the meshes a text file names (whitespace-separated paths, as
``sample_meshes.py`` and ``validation_set.py`` print them; repeated, their union) and ``--skip
LIST`` drops those of the meshes it names, after the merges: e.g. a whole category's run without
the meshes any earlier set held, or with only those (paths compare resolved).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

NEAR, FAR = (4, 5, 6), (10, 20)


def at(summary: dict, policy: str, views: int, key: str = "chamfer_cm") -> float:
    s = summary[policy]
    return s[key][s["views"].index(views)]


def summaries(runs: list[dict], policies: tuple[str, ...], categories, max_views: int) -> dict[str, dict]:
    """``{"overall": summary, category: summary, ...}`` of ``runs`` for ``policies`` and each of
    ``categories`` (names), to ``max_views`` (as ``evaluate``'s)."""
    from nbvplan.evaluation import summarize

    out = {"overall": summarize(runs, policies, max_views)}
    for c in categories:
        out[c] = summarize([r for r in runs if r["category"] == c], policies, max_views)
    return out


def per_seed(doc: dict, seed: int) -> dict[str, dict]:
    """``{"overall": summary, category: summary, ...}`` of one seed's runs alone (as ``evaluate``'s)."""
    return summaries([r for r in doc["runs"] if r["seed"] == seed], tuple(doc["summary"]), doc["by_category"], doc["settings"]["max_views"])


def with_vin_from(doc: dict, other: dict, source: Path) -> dict:
    """``doc`` with its VIN runs replaced by ``other``'s and every summary recomputed, up to the
    views both runs have; SystemExit where ``other`` plans other meshes or seeds."""
    key = lambda r: (r["mesh"], r["seed"])  # noqa: E731
    mine = sorted(key(r) for r in doc["runs"] if r["policy"] == "vin")
    theirs = [r for r in other["runs"] if r["policy"] == "vin"]
    if sorted(key(r) for r in theirs) != mine:
        raise SystemExit(f"error: '{source}' has VIN plans of other meshes or seeds than the run; evaluate the same meshes with the same --seeds")
    max_views = min(doc["settings"]["max_views"], other["settings"]["max_views"])
    return resummarized(doc, [r for r in doc["runs"] if r["policy"] != "vin"] + theirs, tuple(doc["summary"]), max_views)


def pooled(docs: list[dict]) -> dict:
    """The runs of several ``evaluate`` documents as one source of plans for :func:`with_vin_from`:
    every run of each, and the views all of them have (``settings.max_views``, int)."""
    return {"runs": [r for d in docs for r in d["runs"]],
            "settings": {"max_views": min(d["settings"]["max_views"] for d in docs)}}


def resummarized(doc: dict, runs: list[dict], policies: tuple[str, ...], max_views: int) -> dict:
    """``doc`` with ``runs`` of ``policies`` in place of its own and every summary recomputed from
    them to ``max_views``, per category where the runs have several (as ``evaluate``'s)."""
    by_category = summaries(runs, policies, sorted({r["category"] for r in runs}), max_views)
    summary = by_category.pop("overall")
    return doc | {"runs": runs, "meshes": len({r["mesh"] for r in runs}), "settings": doc["settings"] | {"max_views": max_views},
                  "summary": summary, "by_category": by_category if len(by_category) > 1 else {}}


def merged(doc: dict, other: dict, source: Path) -> dict:
    """``doc`` and ``other``, runs of other meshes with the same seeds, as one run: the policies
    both have, up to the views both have, every summary recomputed; SystemExit where the runs
    share a mesh or have other seeds."""
    seeds = lambda d: sorted({r["seed"] for r in d["runs"]})  # noqa: E731
    if seeds(doc) != seeds(other):
        raise SystemExit(f"error: '{source}' has seeds {seeds(other)}, the run {seeds(doc)}; evaluate with the same --seeds")
    shared = {r["mesh"] for r in doc["runs"]} & {r["mesh"] for r in other["runs"]}
    if shared:
        raise SystemExit(f"error: '{source}' plans {len(shared)} of the run's meshes (e.g. '{min(shared)}'); merge runs of other meshes")
    policies = tuple(p for p in doc["summary"] if p in other["summary"])
    max_views = min(doc["settings"]["max_views"], other["settings"]["max_views"])
    runs = [r for r in doc["runs"] + other["runs"] if r["policy"] in policies]
    return resummarized(doc, runs, policies, max_views) | {"seconds": doc["seconds"] + other["seconds"]}


def path_list(paths: list[Path]) -> set[str]:
    """Resolved mesh paths of whitespace-separated path lists; SystemExit for a missing list."""
    for p in paths:
        if not p.is_file():
            raise SystemExit(f"error: '{p}' is not a file; --only and --skip take a text file of mesh paths")
    return {str(Path(n).resolve()) for p in paths for n in p.read_text().split()}


def selected(doc: dict, only: set[str] | None, skip: set[str]) -> dict:
    """``doc`` with the runs of the meshes in ``only`` (resolved paths; None: every mesh) and not in
    ``skip`` alone, every summary recomputed; SystemExit where no mesh is left."""
    names = {m: str(Path(m).resolve()) for m in {r["mesh"] for r in doc["runs"]}}  # each mesh resolved once
    runs = [r for r in doc["runs"] if (only is None or names[r["mesh"]] in only) and names[r["mesh"]] not in skip]
    if not runs:
        raise SystemExit("error: --only / --skip leave no mesh of the run; name lists of the run's mesh paths")
    return resummarized(doc, runs, tuple(doc["summary"]), doc["settings"]["max_views"])


def renamed(doc: dict, names: dict[str, str]) -> dict:
    """``doc`` with the categories named in ``names`` (old -> new) renamed in every run and every
    summary recomputed: two categories given one name are counted as one (e.g. the houses of two
    held-out sets)."""
    runs = [r | {"category": names.get(r["category"], r["category"])} for r in doc["runs"]]
    return resummarized(doc, runs, tuple(doc["summary"]), doc["settings"]["max_views"])


def print_per_seed(doc: dict, seeds: list[int], shown: tuple[int, ...]) -> None:
    print("\nVIN / coverage for each seed alone (the means above are over all seeds):\n")
    print("| group | seed | " + " | ".join(map(str, shown)) + " |")
    print("|---|---:|" + "---:|" * len(shown))
    by_seed = {sd: per_seed(doc, sd) for sd in seeds}
    for name in ("overall", *doc["by_category"]):
        for sd in seeds:
            s = by_seed[sd][name]
            cells = [f"{at(s, 'vin', v) / at(s, 'coverage', v):.2f}" for v in shown]
            print(f"| {name} | {sd} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--bounds", type=Path, action="append", default=[], help="chamfer_bounds.py JSON (repeatable)")
    ap.add_argument("--views", default="2,3,4,5,6,8,10,15,20")
    ap.add_argument("--vin-from", type=Path, action="append", default=[],
                    help="take VIN's plans from this run (repeatable: from these runs together; with --merge, "
                         "they replace the VIN plans of every merged run, so they must hold the same meshes and seeds)")
    ap.add_argument("--merge", type=Path, action="append", default=[],
                    help="also count this run of other meshes with the same seeds (repeatable; its policies and views in common)")
    ap.add_argument("--category", action="append", default=[], metavar="OLD=NEW",
                    help="count category OLD as NEW (repeatable; two categories renamed alike count as one)")
    ap.add_argument("--bootstrap", type=int, default=0, metavar="N",
                    help="also print 95 %% intervals of VIN / coverage at 4 to 6 views from N resamples of the meshes")
    ap.add_argument("--bootstrap-seed", type=int, default=0)
    ap.add_argument("--only", type=Path, action="append", default=[], metavar="LIST",
                    help="keep only the meshes this path list names (repeatable: their union)")
    ap.add_argument("--skip", type=Path, action="append", default=[], metavar="LIST",
                    help="drop the meshes this path list names (repeatable)")
    a = ap.parse_args()
    doc = json.loads((a.run / "evaluate.json").read_text())
    for other in a.merge:
        doc = merged(doc, json.loads((other / "evaluate.json").read_text()), other)
        print(f"(with the plans of {other})")
    if a.vin_from:
        sources = pooled([json.loads((path / "evaluate.json").read_text()) for path in a.vin_from])
        names = ", ".join(map(str, a.vin_from))
        doc = with_vin_from(doc, sources, Path(names))
        print(f"(VIN's plans from {names})")
    if a.category:
        pairs = [c.split("=", 1) for c in a.category]
        if any(len(p) != 2 or not all(p) for p in pairs):
            raise SystemExit("error: --category takes OLD=NEW, e.g. val_houses=houses")
        doc = renamed(doc, dict(pairs))
    if a.only or a.skip:
        before = doc["meshes"]
        doc = selected(doc, path_list(a.only) if a.only else None, path_list(a.skip))
        print(f"({doc['meshes']} of the {before} meshes kept by --only / --skip)")
    summary, cats = doc["summary"], doc["by_category"]
    groups = {"overall": summary, **cats}
    for p in ("vin", "coverage"):
        if p not in summary:
            raise SystemExit(f"error: '{a.run}' has no '{p}' runs; evaluate with --policies vin,coverage,random[,oracle]")
    policies = list(summary)
    have = set(summary["vin"]["views"])
    if not set(NEAR) <= have:
        raise SystemExit(f"error: the run's VIN plans stop before {max(NEAR)} views; evaluate with --max-views {max(NEAR)} or more")
    views = [int(v) for v in a.views.split(",") if int(v) in have]
    print(f"# {a.run}: {doc['meshes']} meshes, {doc['seconds']:.0f} s\n")
    print("| views | " + " | ".join(policies) + " | vin / coverage |")
    print("|---:|" + "---:|" * (len(policies) + 1))
    for v in views:
        cells = [f"{at(summary, p, v):.2f}" for p in policies]
        print(f"| {v} | " + " | ".join(cells) + f" | {at(summary, 'vin', v) / at(summary, 'coverage', v):.2f} |")
    shown = tuple(v for v in (3, *NEAR, *FAR) if v in have)
    print("\nVIN / coverage per category:\n")
    print("| category (meshes) | " + " | ".join(map(str, shown)) + " |")
    print("|---|" + "---:|" * len(shown))
    for name, s in cats.items():
        cells = [f"{at(s, 'vin', v) / at(s, 'coverage', v):.2f}" for v in shown]
        meshes = len({r["mesh"] for r in doc["runs"] if r["category"] == name})
        print(f"| {name} ({meshes}) | " + " | ".join(cells) + " |")
    by_mesh: dict[tuple[str, int], dict[str, list[float]]] = {}
    for r in doc["runs"]:
        by_mesh.setdefault((r["mesh"], r["seed"]), {})[r["policy"]] = [x["chamfer_cm"] for x in r["steps"]]
    wins = [sum(m["vin"][v - 1] < m["coverage"][v - 1] for m in by_mesh.values()) for v in NEAR]
    if "oracle" in summary:
        print("\nThe greedy oracle, which VIN imitates, over coverage (a perfect imitation of it would score this):\n")
        print("| group | " + " | ".join(map(str, shown)) + " |")
        print("|---|" + "---:|" * len(shown))
        for name, s in groups.items():
            print(f"| {name} | " + " | ".join(f"{at(s, 'oracle', v) / at(s, 'coverage', v):.2f}" for v in shown) + " |")
    rel = ", ".join(f"{p} " + "/".join(f"{at(summary, p, v, 'chamfer_rel') / at(summary, 'coverage', v, 'chamfer_rel'):.2f}" for v in NEAR)
                    for p in policies if p != "coverage")
    print(f"\nEvery mesh alike (Chamfer / bbox diagonal), over coverage at {', '.join(map(str, NEAR))} views: {rel}")
    seeds = sorted({r["seed"] for r in doc["runs"]})
    if len(seeds) > 1:
        print_per_seed(doc, seeds, shown)
    print(f"\nVIN below coverage on {', '.join(map(str, wins))} of {len(by_mesh)} (mesh, seed) runs at {', '.join(map(str, NEAR))} views")
    behind = [f"{name} @{v} ({at(s, 'vin', v) / at(s, 'coverage', v):.4f})" for name, s in groups.items()
              for v in s["vin"]["views"] if v > 2 and at(s, "vin", v) > at(s, "coverage", v)]
    print("VIN behind coverage (vin / coverage): " + (", ".join(behind) or "nowhere"))
    print("\nTarget:")
    for v in NEAR:
        for name, s in groups.items():
            r = at(s, "vin", v) / at(s, "coverage", v)
            print(f"- {v} views, {name}: vin / coverage {r:.3f} ({'met' if r <= 0.8 else f'missed by {r - 0.8:.3f}'})")
    print_gap(groups)
    if "random" not in summary and any(v in have for v in FAR):
        print(f"- {' and '.join(str(v) for v in FAR if v in have)} views: the run has no random plans to set VIN against "
              "(evaluate with --policies vin,coverage,random)")
    for v in (v for v in FAR if v in have and "random" in summary):
        for name, s in groups.items():
            best = min(at(s, "coverage", v), at(s, "random", v))
            r = at(s, "vin", v) / best
            print(f"- {v} views, {name}: vin / best(coverage, random) {r:.3f} ({'met' if r <= 1.0 else f'missed by {100 * (r - 1):.1f} %'})")
    bounds_docs = [json.loads(path.read_text()) for path in a.bounds]
    for path, b in zip(a.bounds, bounds_docs):
        print_bounds(doc, b, path)
    best4_seeds = {b["seed"]: b for b in bounds_docs if "best4_cm" in b["summary"]["overall"]}
    if len(seeds) > 1 and sorted(best4_seeds) == seeds:
        print_bounds_over_seeds(doc, [best4_seeds[sd] for sd in seeds])
    if a.bootstrap:
        print_bootstrap(doc, a.bootstrap, a.bootstrap_seed)


def print_gap(groups: dict) -> None:
    """Where the overall mean misses 0.8 x coverage: each category's share of the overall mean's
    distance above the target, in cm (the categories' shares add up to the overall one)."""
    n = groups["overall"]["vin"]["runs"]
    print("\nOverall mean Chamfer distance above 0.8 x coverage's (cm; + above the target), and each category's part of it:")
    for v in NEAR:
        parts = []
        for name, s in groups.items():
            parts.append(f"{name} {s['vin']['runs'] * (at(s, 'vin', v) - 0.8 * at(s, 'coverage', v)) / n:+.3f}")
        print(f"- {v} views: " + ", ".join(parts))


def bounds_over_seeds(doc: dict, bounds_docs: list[dict]) -> dict[str, dict]:
    """The target at 4 to 6 views, on the run's means over all its seeds, against bounds that hold
    for any policy keeping the paper's base views: one ``chamfer_bounds.py`` JSON (with the best
    4-view plan) per seed of the run, on the run's meshes.

    Returns ``{group: {"need": {4: cm, 5: cm, 6: cm}, "vin": {4: cm, 5: cm, 6: cm}, "best4": cm,
    "greedy4": cm, "all": cm, "all_completeness": cm}}`` for the groups the bounds have (floats). ``best4`` is the mean over
    (mesh, seed) of the best 4-view plan of all, so no policy's 4-view mean is below it; ``all``
    and ``all_completeness`` are the means with every candidate captured (completeness only falls
    as views are added, so 2 x need - all_completeness is the mean accuracy a plan at the target
    would need).
    """
    seeds = sorted({r["seed"] for r in doc["runs"]})
    if sorted(b["seed"] for b in bounds_docs) != seeds:
        raise SystemExit(f"error: the bounds are for seeds {sorted(b['seed'] for b in bounds_docs)}, the run has {seeds}; "
                         "run chamfer_bounds.py once per seed of the run")
    groups = {"overall": doc["summary"], **doc["by_category"]}
    out = {}
    for name, s in groups.items():
        rows = [b["summary"].get(name) for b in bounds_docs]
        if any(r is None or "best4_cm" not in r for r in rows):
            continue
        if any(r["meshes"] * len(seeds) != s["coverage"]["runs"] for r in rows):
            raise SystemExit(f"error: the bounds of '{name}' are on other meshes than the run's; run chamfer_bounds.py on the run's meshes")
        mean = lambda k: sum(r[k] for r in rows) / len(rows)  # noqa: E731  (every seed has the same meshes)
        out[name] = {"need": {v: 0.8 * at(s, "coverage", v) for v in NEAR}, "vin": {v: at(s, "vin", v) for v in NEAR},
                     "best4": mean("best4_cm"), "greedy4": mean("greedy4_cm"), "all": mean("all_cm"),
                     "all_completeness": mean("all_completeness_cm")}
    return out


def print_bounds_over_seeds(doc: dict, bounds_docs: list[dict]) -> None:
    """:func:`bounds_over_seeds` as the target's own figures: the means over every seed of the run."""
    seeds = sorted(b["seed"] for b in bounds_docs)
    print(f"\nWhat the target asks on the means over seeds {', '.join(map(str, seeds))} (the target's own figures; "
          "best 4-view plan of all per mesh and seed, experiments/chamfer_bounds.py):\n")
    print("| group | target @4 | best 4-view plan | best / coverage @4 | greedy oracle @4 | vin @4 | @4 | target @5 | "
          "target @6 | all views | accuracy needed @5 / @6 |")
    print("|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|")
    for name, g in bounds_over_seeds(doc, bounds_docs).items():
        acc = " / ".join(f"{2 * g['need'][v] - g['all_completeness']:.3f}" for v in (5, 6))
        print(f"| {name} | {g['need'][4]:.3f} | {g['best4']:.3f} | {0.8 * g['best4'] / g['need'][4]:.3f} | {g['greedy4']:.3f} | "
              f"{g['vin'][4]:.3f} | {'reachable' if g['best4'] <= g['need'][4] else 'out of reach of any policy'} | "
              f"{g['need'][5]:.3f} | {g['need'][6]:.3f} | {g['all']:.3f} | {acc} |")


def mesh_means(doc: dict, views: tuple[int, ...] = NEAR, policies: tuple[str, ...] = ("vin", "coverage")
               ) -> tuple[list[str], list[str], dict[str, np.ndarray]]:
    """Each mesh's Chamfer distance (cm) after each of ``views`` for each of ``policies``, the
    mean over its seeds: ``(meshes, categories, {policy: (M, V) float64})``, meshes in sorted
    order. Every mesh has the run's seeds, so the mean of the rows of a group is that group's mean
    over its (mesh, seed) plans, the figure the target is set on."""
    from nbvplan.evaluation import metric_series as _series

    top = max(views)
    rows: dict[str, dict[str, list[np.ndarray]]] = {}
    category: dict[str, str] = {}
    for r in doc["runs"]:
        if r["policy"] in policies:
            rows.setdefault(r["mesh"], {p: [] for p in policies})[r["policy"]].append(_series(r, "chamfer_cm", top))
            category[r["mesh"]] = r["category"]
    meshes = sorted(rows)
    cols = [v - 1 for v in views]
    table = {p: np.stack([np.mean(rows[m][p], axis=0)[cols] for m in meshes]) for p in policies}
    return meshes, [category[m] for m in meshes], table


def bootstrap_ratios(doc: dict, n: int, seed: int = 0, views: tuple[int, ...] = NEAR, policy: str = "vin") -> dict[str, dict]:
    """How far ``policy`` / coverage moves with the draw of validation meshes: ``n`` resamples of
    the meshes with replacement (a mesh keeps all its seeds; the overall group resamples within
    each category, keeping the set's make-up), the ratio of the group's means in each. The draws
    depend on ``seed`` and the run's meshes only, so two policies are compared on the same ones.

    Returns ``{group: {"meshes": int, "ratio": (V,), "low": (V,), "high": (V,), "met": (V,)}}``
    (float64 arrays, one entry per view of ``views``): the group's mesh count, the run's own ratio, the 2.5 and 97.5 percentiles of the
    resampled ratios and the share of resamples at or below 0.8. These are intervals over the
    meshes for one set of weights; a refit moves the figures too (the fits table of docs/vin-experiments.md).
    """
    meshes, cats, t = mesh_means(doc, views, (policy, "coverage"))
    cats = np.asarray(cats)
    rng = np.random.default_rng(seed)
    names = sorted(set(cats))
    members = {c: np.flatnonzero(cats == c) for c in names}
    draws = {c: members[c][rng.integers(0, len(members[c]), size=(n, len(members[c])))] for c in names}  # (n, m_c)
    out = {}
    for name in ("overall", *names) if len(names) > 1 else ("overall",):
        idx = np.concatenate([draws[c] for c in names], axis=1) if name == "overall" else draws[name]
        keep = np.arange(len(meshes)) if name == "overall" else members[name]
        ratios = t[policy][idx].mean(axis=1) / t["coverage"][idx].mean(axis=1)  # (n, V)
        out[name] = {"meshes": len(keep), "ratio": t[policy][keep].mean(axis=0) / t["coverage"][keep].mean(axis=0),
                     "low": np.percentile(ratios, 2.5, axis=0), "high": np.percentile(ratios, 97.5, axis=0),
                     "met": (ratios <= 0.8).mean(axis=0)}
    return out


def print_bootstrap(doc: dict, n: int, seed: int) -> None:
    """:func:`bootstrap_ratios` as a table, for VIN and (where the run has it) the greedy oracle."""
    policies = [p for p in ("vin", "oracle") if p in doc["summary"]]
    print(f"\nOver coverage with a 95 % interval over the draw of meshes ({n} resamples, seed {seed}; "
          "share of resamples at or below 0.8 in brackets):\n")
    print("| group (meshes) | policy | " + " | ".join(f"{v} views" for v in NEAR) + " |")
    print("|---|---|" + "---:|" * len(NEAR))
    res = {p: bootstrap_ratios(doc, n, seed, policy=p) for p in policies}
    for name in res["vin"]:
        for p in policies:
            g = res[p][name]
            cells = [f"{g['ratio'][i]:.2f} ({g['low'][i]:.2f} to {g['high'][i]:.2f}) [{100 * g['met'][i]:.0f} %]" for i in range(len(NEAR))]
            print(f"| {name} ({g['meshes']}) | {p} | " + " | ".join(cells) + " |")


def print_bounds(doc: dict, bounds_doc: dict, source: Path) -> None:
    """What the target asks, against ``experiments/chamfer_bounds.py``'s figures for one seed: the
    run's figures of that seed alone where it has several."""
    seed, bounds = bounds_doc["seed"], bounds_doc["summary"]
    seeds = sorted({r["seed"] for r in doc["runs"]})
    if seed not in seeds or bounds["overall"]["meshes"] != doc["meshes"]:
        raise SystemExit(f"error: '{source}' is for seed {seed} on {bounds['overall']['meshes']} meshes, the run has seeds "
                         f"{seeds} on {doc['meshes']}; run chamfer_bounds.py on the run's meshes with one of its seeds")
    ref = per_seed(doc, seed) if len(seeds) > 1 else {"overall": doc["summary"], **doc["by_category"]}
    print(f"\nWhat the target asks ({source}, experiments/chamfer_bounds.py; seed {seed}" + (" alone" if len(seeds) > 1 else "") + "):")
    for name, s in ref.items():
        b = bounds.get(name)
        if b is None:
            continue
        if "best4_cm" in b:
            need4 = 0.8 * at(s, "coverage", 4)
            print(f"- {name} ({b['meshes']} meshes), 4 views: the target needs {need4:.2f} cm; the best 4-view plan of all "
                  f"gives {b['best4_cm']:.2f} ({'reachable' if b['best4_cm'] <= need4 else 'out of reach'}), the greedy oracle "
                  f"{b['greedy4_cm']:.2f}, vin {at(s, 'vin', 4):.2f}")
            # Chamfer = (accuracy + completeness) / 2 and completeness only falls as views are added,
            # so a plan at the target needs a mean accuracy of at most 2 * target - completeness(all).
            lowest = min(min(s[p]["accuracy"]) for p in s) * 100
            for v in NEAR[1:]:
                need = 0.8 * at(s, "coverage", v)
                acc_need = 2 * need - b["all_completeness_cm"]
                print(f"- {name}, {v} views: the target needs {need:.2f} cm; all candidates captured give "
                      f"{b['all_cm']:.2f} (accuracy {b['all_accuracy_cm']:.2f}, completeness {b['all_completeness_cm']:.2f}); "
                      f"reaching it needs a mean accuracy <= {acc_need:.2f} cm, the lowest of any policy at any step here "
                      f"is {lowest:.2f}; vin {at(s, 'vin', v):.2f}")
        if "lookahead_cm" in b:
            views = range(3, 3 + len(b["lookahead_cm"]))
            cells = ", ".join(f"{v}: {g / at(s, 'coverage', v):.2f} / {h / at(s, 'coverage', v):.2f}"
                              for v, g, h in zip(views, b["greedy_cm"], b["lookahead_cm"]))
            print(f"- {name}, over coverage, greedy oracle / two-step lookahead oracle (top {bounds_doc['lookahead']}): {cells}; "
                  "vin " + ", ".join(f"{at(s, 'vin', v) / at(s, 'coverage', v):.2f}" for v in views))


if __name__ == "__main__":
    main()
