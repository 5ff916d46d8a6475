"""Evaluation at scale: the same results from 1 or 2 worker processes and from Ray, and resuming."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from nbvplan.evaluation import EvaluateConfig, evaluate, without_timings

from .conftest import SMALL, box_mesh, fenced_block, rock

CFG = EvaluateConfig(policies=("coverage", "random"), seeds=(0,), max_views=5, scene=SMALL)


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("meshes")
    (root / "rocks").mkdir()
    (root / "blocks").mkdir()
    for i in range(2):
        rock(i).to_trimesh().export(str(root / "rocks" / f"rock{i}.ply"))
    fenced_block().to_trimesh().export(str(root / "blocks" / "fenced.ply"))
    box_mesh((0, 0, 0), (2, 1, 1)).to_trimesh().export(str(root / "blocks" / "box.ply"))
    return root


def test_workers_give_the_same_results_bit_for_bit(mesh_dir):
    one = evaluate([mesh_dir], CFG, workers=1)
    two = evaluate([mesh_dir], CFG, workers=2)
    assert one["meshes"] == 4 and set(one["by_category"]) == {"blocks", "rocks"}
    assert without_timings(one) == without_timings(two)


def test_ray_gives_the_same_results(mesh_dir):
    pytest.importorskip("ray")
    one = evaluate([mesh_dir], CFG, workers=1)
    ray = evaluate([mesh_dir], CFG, workers=2, ray_address="local")
    assert without_timings(one) == without_timings(ray)


def test_store_resumes_and_ignores_other_settings(mesh_dir, tmp_path):
    store = tmp_path / "meshes"
    seen = []
    first = evaluate([mesh_dir], CFG, store=store, on_mesh=seen.append)
    assert len(list(store.glob("*.json"))) == 4 and not any(m["resumed"] for m in seen)
    seen.clear()
    again = evaluate([mesh_dir], CFG, store=store, on_mesh=seen.append)
    assert all(m["resumed"] for m in seen) and without_timings(first) == without_timings(again)
    seen.clear()
    other = EvaluateConfig(policies=("coverage",), seeds=(0,), max_views=4, scene=SMALL)
    evaluate([mesh_dir], other, store=store, on_mesh=seen.append)
    assert not any(m["resumed"] for m in seen)  # other settings: nothing reused


def _evaluate_cmd(mesh_dir, out):
    return [sys.executable, "-m", "nbvplan.cli", "evaluate", str(mesh_dir), "--policies", "coverage,random", "--max-views", "5",
            "--width", "96", "--height", "96", "--candidates", "24", "--out", str(out), "--no-html"]


def test_interrupted_evaluate_resumes_to_the_same_result(mesh_dir, tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    out = tmp_path / "run"
    # A background job of a non-interactive shell (CI) inherits SIGINT ignored: restore the default
    # so that Python turns Ctrl-C into KeyboardInterrupt, as in a terminal.
    proc = subprocess.Popen(
        _evaluate_cmd(mesh_dir, out), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 300
    while time.time() < deadline and len(list((out / "meshes").glob("*.json"))) < 1:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    stored = list((out / "meshes").glob("*.json"))
    assert 1 <= len(stored) < 4
    assert not (out / "evaluate.json").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]  # nothing half-written
    r = subprocess.run(_evaluate_cmd(mesh_dir, out), env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("(resumed)") == len(stored)
    full = tmp_path / "full"
    r = subprocess.run(_evaluate_cmd(mesh_dir, full), env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    a = json.loads((out / "evaluate.json").read_text())
    b = json.loads((full / "evaluate.json").read_text())
    assert without_timings(a) == without_timings(b)


def test_categories_from_a_manifest(mesh_dir, tmp_path):
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps([
        {"file": str(mesh_dir / "rocks" / "rock0.ply"), "category": "stone"},
        {"file": str(mesh_dir / "blocks" / "box.ply"), "category": "stone"},
    ]))
    cfg = EvaluateConfig(policies=("random",), seeds=(0,), max_views=3, scene=SMALL)
    doc = evaluate([mesh_dir], cfg, categories=manifest)
    cats = {r["name"]: r["category"] for r in doc["runs"]}
    assert cats == {"rock0": "stone", "box": "stone", "rock1": "rocks", "fenced": "blocks"}
    assert set(doc["by_category"]) == {"stone", "rocks", "blocks"}
    manifest.write_text("[]")
    with pytest.raises(Exception, match="names no file"):
        evaluate([mesh_dir], cfg, categories=manifest)


def test_store_reruns_vin_when_its_weights_or_scoring_change(mesh_dir, tmp_path):
    """Stored VIN results are keyed on the weights file and the JSON beside it."""
    import shutil

    from nbvplan.scoring.vin import default_weights

    w = tmp_path / "w" / "vin.safetensors"
    w.parent.mkdir()
    shutil.copy(default_weights(), w)
    shutil.copy(default_weights().with_suffix(".json"), w.with_suffix(".json"))
    cfg = EvaluateConfig(policies=("vin",), seeds=(0,), max_views=4, scene=SMALL, weights=str(w))
    box = [mesh_dir / "blocks" / "box.ply"]
    store = tmp_path / "meshes"

    def resumed(c):
        seen = []
        doc = evaluate(box, c, store=store, on_mesh=seen.append)
        return [m["resumed"] for m in seen], doc

    first = resumed(cfg)[1]
    assert resumed(cfg)[0] == [True]
    meta = json.loads(w.with_suffix(".json").read_text())
    meta["command"] = meta.get("command", "") + " (copied)"  # the same network, but the file changed
    w.with_suffix(".json").write_text(json.dumps(meta))
    again = resumed(cfg)
    assert again[0] == [False]
    assert again[1]["runs"][0]["steps"] == first["runs"][0]["steps"]  # the same network plans the same
