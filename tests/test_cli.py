"""CLI tests: success paths and each bad input gives one line, exit 2, no traceback, nothing written."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nbvplan.cli import app

from .conftest import fenced_block

SMALL_ARGS = ["--width", "64", "--height", "64", "--candidates", "24", "--quiet"]
PLAN = ["--policy", "coverage"]
runner = CliRunner()


@pytest.fixture(scope="module")
def mesh_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("m") / "block.ply"
    fenced_block().to_trimesh().export(str(p))
    return p


def test_help_lists_every_command_without_importing_torch_or_open3d():
    """``nbvplan --help`` lists the six commands in the order of the README, and answers at once:
    the CLI defers torch and Open3D to the commands that use them."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom nbvplan.cli import main\nsys.argv = ['nbvplan', '--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print('heavy:', sorted(m for m in ('torch', 'open3d', 'matplotlib', 'plotly') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip().endswith("heavy: []"), r.stdout
    listed = [ln.split()[0] for ln in r.stdout.split("Commands:")[1].splitlines() if ln.startswith("  ")]
    assert listed == ["plan", "evaluate", "next", "capture", "generate", "train"]


def test_plan_writes_results_and_a_json_line(mesh_file, tmp_path):
    out = tmp_path / "run"
    r = runner.invoke(app, ["plan", str(mesh_file), "--max-views", "4", "--out", str(out), "--json", *PLAN, *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout.strip())
    assert summary["views"] == 4 and summary["chamfer_m"] > 0
    assert len(r.stdout.strip().splitlines()) == 1
    for name in ("poses.json", "cloud.ply", "report.json", "report.md"):
        assert (out / name).is_file()
    poses = json.loads((out / "poses.json").read_text())
    assert len(poses["views"]) == 4 and poses["conventions"]["camera_axes"].startswith("OpenCV")
    pose = np.array(poses["views"][2]["camera_to_world"])
    assert np.allclose(pose[:3, 3], poses["views"][2]["position"])
    md = (out / "report.md").read_text()
    assert "| views |" in md and "no --clearance set" in md and "closer than the" not in md
    assert json.loads((out / "report.json").read_text())["totals"]["legs_closer_than_clearance_to_mesh"] is None
    # Results already there: refused without --force, replaced with it.
    r = runner.invoke(app, ["plan", str(mesh_file), "--max-views", "4", "--out", str(out), *PLAN, *SMALL_ARGS])
    assert r.exit_code == 2 and "--force" in r.output
    r = runner.invoke(app, ["plan", str(mesh_file), "--max-views", "3", "--out", str(out), "--force", *PLAN, *SMALL_ARGS])
    assert r.exit_code == 0
    assert len(json.loads((out / "poses.json").read_text())["views"]) == 3


def _bad_files(tmp_path):
    files = {}
    files["missing"] = tmp_path / "nope.obj"
    p = tmp_path / "notmesh.ply"
    p.write_bytes(b"\x00\x01 this is not a mesh at all \xff" * 20)
    files["not a mesh"] = p
    p = tmp_path / "empty.obj"
    p.write_text("# nothing here\n")
    files["empty"] = p
    p = tmp_path / "nan.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 nan\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\n")
    files["nan"] = p
    p = tmp_path / "flat.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n")
    files["flat"] = p
    p = tmp_path / "points.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 1\n")
    files["no faces"] = p
    return files


@pytest.mark.parametrize("case", ["missing", "not a mesh", "empty", "nan", "flat", "no faces"])
def test_bad_mesh_files(case, tmp_path):
    path = _bad_files(tmp_path)[case]
    out = tmp_path / "out"
    r = runner.invoke(app, ["plan", str(path), "--out", str(out), *PLAN, *SMALL_ARGS])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert str(path.name) in lines[0] or "does not exist" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--policy", "foo"], "unknown --policy 'foo'; choose one of: vin, coverage, volumetric, random, uniform, oracle"),
        (["--max-views", "1"], "--max-views 1 is out of range"),
        (["--max-views", "25"], "--max-views 25 is out of range; give 2 to 24"),
        (["--radii", "a,b"], "--radii"),
        (["--elevation", "10"], "--elevation"),
        (["--tau", "-1"], "--tau"),
        (["--voxel", "0"], "--voxel 0.0 is not a positive length"),
        (["--score-voxel", "-1"], "--score-voxel -1.0 is not a positive length"),
        (["--scale-to", "0"], "--scale-to"),
        (["--time-budget", "-5"], "--time-budget -5.0 is not positive"),
        (["--distance-budget", "0"], "--distance-budget 0.0 is not positive"),
        (["--speed", "0mph"], "speed '0mph' is not positive"),
        (["--speed", "fast"], "speed 'fast' is not a number with a unit"),
        (["--select", "best"], "unknown --select 'best'"),
    ],
)
def test_bad_options(mesh_file, tmp_path, args, message):
    out = tmp_path / "out"
    r = runner.invoke(app, ["plan", str(mesh_file), "--out", str(out), *PLAN, *SMALL_ARGS, *args])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert not out.exists()


def test_evaluate_writes_tables(mesh_file, tmp_path):
    out = tmp_path / "ev"
    r = runner.invoke(app, ["evaluate", str(mesh_file), "--policies", "coverage,random", "--max-views", "4", "--seeds", "0,1", "--out", str(out), "--json", *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "evaluate.json").read_text())
    assert set(doc["summary"]) == {"coverage", "random"} and doc["summary"]["random"]["runs"] == 2
    assert doc["summary"]["coverage"]["views"] == [2, 3, 4]
    assert "## Chamfer distance (cm)" in (out / "evaluate.md").read_text()
    r = runner.invoke(app, ["evaluate", str(mesh_file), "--policies", "coverage,bogus", "--out", str(tmp_path / "x"), *SMALL_ARGS])
    assert r.exit_code == 2 and "unknown policy 'bogus'; choose one of: vin, coverage" in r.stderr
    assert not (tmp_path / "x").exists()


def test_generate_houses_is_deterministic(tmp_path):
    r = runner.invoke(app, ["generate", "houses", "--count", "2", "--out", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["generate", "houses", "--count", "2", "--out", str(tmp_path / "b")])
    for name in ("house_0000.obj", "house_0001.obj"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_generate_compounds_writes_the_layout_asked_for(tmp_path):
    from nbvplan.houses import generate_compound
    from nbvplan.mesh import load_mesh

    r = runner.invoke(app, ["generate", "houses", "--kind", "courtyard", "--count", "2", "--seed", "4", "--format", "ply", "--out", str(tmp_path / "c")])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["compound_0004.ply", "compound_0005.ply"]
    got, want = load_mesh(tmp_path / "c" / "compound_0005.ply"), generate_compound(5, "courtyard")
    assert got.faces.shape == want.faces.shape and np.allclose(np.sort(got.vertices, axis=0), np.sort(want.vertices, axis=0), atol=1e-5)
    r = runner.invoke(app, ["generate", "houses", "--kind", "castle", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--kind" in r.stderr and not (tmp_path / "x").exists()


def test_accuracy_to_the_mesh_surface(mesh_file, tmp_path):
    acc = {}
    for mode in ("samples", "surface"):
        r = runner.invoke(app, ["plan", str(mesh_file), "--max-views", "4", "--accuracy", mode, "--out", str(tmp_path / mode), *PLAN, *SMALL_ARGS])
        assert r.exit_code == 0, r.output
        report = json.loads((tmp_path / mode / "report.json").read_text())
        assert report["scene"]["accuracy"] == mode
        acc[mode] = [s["accuracy"] for s in report["steps"]]
    assert all(b < a for a, b in zip(acc["samples"], acc["surface"]))  # the same plan, closer to the surface
    r = runner.invoke(app, ["plan", str(mesh_file), "--accuracy", "mesh", "--out", str(tmp_path / "x"), *PLAN, *SMALL_ARGS])
    assert r.exit_code == 2 and not (tmp_path / "x").exists()


def test_bad_weights_on_the_command_line(mesh_file, tmp_path):
    bad = tmp_path / "w.safetensors"
    r = runner.invoke(app, ["plan", str(mesh_file), "--policy", "vin", "--weights", str(bad), "--out", str(tmp_path / "o"), *SMALL_ARGS])
    assert r.exit_code == 2 and "do not exist" in r.stderr and not (tmp_path / "o").exists()
    bad.write_bytes(b"junk")
    (tmp_path / "w.json").write_text("{not json")
    r = runner.invoke(app, ["plan", str(mesh_file), "--policy", "vin", "--weights", str(bad), "--out", str(tmp_path / "o"), *SMALL_ARGS])
    assert r.exit_code == 2 and "not valid JSON" in r.stderr
    r = runner.invoke(app, ["train", "fit", str(tmp_path), "--out", str(tmp_path / "v.safetensors")])
    assert r.exit_code == 2 and "not an nbvplan dataset" in r.stderr
    for opt, msg in (
        (["--stage-weight", "3=3,four=2"], "part 'four=2' is not STAGE=WEIGHT"), (["--stage-weight", "3=-1"], "part '3=-1'"),
        (["--stage-weight", "3=1,3=2"], "names a stage twice"), (["--members", "2", "--workers", "0"], "--workers 0 is not positive"),
        (["--lr", "-1"], "--lr -1.0 is not a positive number"), (["--category-weight", "houses=2"], "No such option: --category-weight"),
        (["--stage-members", "2=0"], "part '2=0' is not STAGE=COUNT"), (["--stage-members", "2=1,2=2"], "names a stage twice"),
        (["--labels", "ranks"], "unknown --labels 'ranks'; choose one of: rri, remaining"),
    ):
        r = runner.invoke(app, ["train", "fit", str(tmp_path), "--out", str(tmp_path / "v.safetensors"), *opt])
        assert r.exit_code == 2 and msg in r.stderr and not (tmp_path / "v.safetensors").exists()


def test_vin_takes_the_sensors_shipped_weights_unless_told_otherwise(mesh_file, tmp_path):
    """Without --weights, VIN plans and evaluates under --depth-noise realsense with the shipped
    realsense weights (the same plan as naming them), under any other noise model with the default
    ones; --weights default keeps the default ones under the D435's noise."""

    def plan(name, *opts):
        out = tmp_path / name
        r = runner.invoke(app, ["plan", str(mesh_file), "--max-views", "4", "--order", "greedy", "--out", str(out), "--scale-to", "1.5", "--no-html", *opts, *SMALL_ARGS])
        assert r.exit_code == 0, r.output
        return Path(json.loads((out / "report.json").read_text())["settings"]["weights"]), (out / "poses.json").read_bytes()

    auto, auto_poses = plan("auto", "--depth-noise", "realsense")
    named, named_poses = plan("named", "--depth-noise", "realsense", "--weights", "realsense")
    assert auto == named and auto.name == "vin-realsense.safetensors" and auto_poses == named_poses
    assert plan("told", "--depth-noise", "realsense", "--weights", "default")[0].name == "vin.safetensors"
    for noise in ("none", "kinect"):
        assert plan(noise, "--depth-noise", noise)[0].name == "vin.safetensors"
    out = tmp_path / "e"
    r = runner.invoke(app, ["evaluate", str(mesh_file), "--policies", "vin", "--max-views", "3", "--depth-noise", "realsense", "--scale-to", "1.5", "--no-html", "--out", str(out), *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    assert Path(json.loads((out / "evaluate.json").read_text())["settings"]["weights"]).name == "vin-realsense.safetensors"


def test_train_data_records_the_captures_noise_and_scale(mesh_file, tmp_path):
    """--depth-noise, --noise-seed and --scale-to reach the dataset's settings: a dataset holding
    the mesh with exactly those settings resumes with nothing to do, one of another noise seed is
    refused; a bad --scale-to is one error line and writes nothing."""
    import dataclasses

    from nbvplan.dataset import DATASET_FORMAT, DataConfig
    from nbvplan.scene import SceneConfig

    out = tmp_path / "d"
    (out / "shards").mkdir(parents=True)
    (out / "shards" / "block.npz").write_bytes(b"")
    settings = {"data": dataclasses.asdict(DataConfig(stages=1, scale_to=1.5)), "scene": dataclasses.asdict(SceneConfig(depth_noise="realsense", noise_seed=4))}
    manifest = {"format": DATASET_FORMAT, "settings": settings, "meshes": {str(mesh_file): {"shard": "shards/block.npz", "category": "m", "split": "val"}}}
    (out / "manifest.json").write_text(json.dumps(manifest))
    args = ["train", "data", str(mesh_file), "--stages", "1", "--workers", "1", "--out", str(out), "--depth-noise", "realsense", "--scale-to", "1.5"]
    r = runner.invoke(app, [*args, "--noise-seed", "4"])
    assert r.exit_code == 0 and "1 meshes" in r.output, r.output
    assert json.loads((out / "manifest.json").read_text())["settings"] == json.loads(json.dumps(settings))
    r = runner.invoke(app, [*args, "--noise-seed", "5"])
    assert r.exit_code == 2 and "other settings" in r.stderr
    r = runner.invoke(app, ["train", "data", str(mesh_file), "--out", str(tmp_path / "bad"), "--scale-to", "0"])
    assert r.exit_code == 2 and "--scale-to 0.0 is not a positive length" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


def test_train_all_passes_stage_weights_to_its_fit(tmp_path):
    """The recipe's --stage-weight and --lr reach the fit: the same weights as train fit with them on
    that dataset."""
    w = tmp_path / "all.safetensors"
    weighting = ["--stage-weight", "3=3,4=3", "--lr", "5e-4"]
    r = runner.invoke(app, ["train", "all", "--quick", "--workers", "1", "--out", str(tmp_path / "t"), "--weights", str(w), *weighting])
    assert r.exit_code == 0, r.output
    meta = json.loads(w.with_suffix(".json").read_text())
    assert meta["fit"]["stage_weights"] == [[3, 3.0], [4, 3.0]] and meta["fit"]["lr"] == 5e-4
    for extra, same in (([], False), (weighting[:2], False), (weighting, True)):
        alone = tmp_path / f"fit{len(extra)}.safetensors"
        r = runner.invoke(app, ["train", "fit", str(tmp_path / "t" / "dataset"), "--epochs", "1", "--out", str(alone), *extra])
        assert r.exit_code == 0, r.output
        assert (alone.read_bytes() == w.read_bytes()) == same
    r = runner.invoke(app, ["train", "all", "--quick", "--out", str(tmp_path / "t"), "--weights", str(tmp_path / "x.safetensors"), "--stage-weight", "3=x"])
    assert r.exit_code == 2 and "part '3=x'" in r.stderr and not (tmp_path / "x.safetensors").exists()
    r = runner.invoke(app, ["train", "all", "--quick", "--out", str(tmp_path / "t"), "--weights", str(tmp_path / "x.safetensors"), "--lr", "0"])
    assert r.exit_code == 2 and "--lr 0.0 is not a positive number" in r.stderr and not (tmp_path / "x.safetensors").exists()


def test_train_all_fits_an_ensemble_member_per_process(tmp_path):
    """--members 2 with --workers 2: two members of seeds 0 and 1, each logged, in one weights file."""
    w = tmp_path / "ens.safetensors"
    r = runner.invoke(app, ["train", "all", "--quick", "--workers", "2", "--members", "2", "--out", str(tmp_path / "t"), "--weights", str(w)])
    assert r.exit_code == 0, r.output
    assert "member 0 epoch 1" in r.output and "member 1 epoch 1" in r.output
    meta = json.loads(w.with_suffix(".json").read_text())
    assert meta["model"]["members"] == 2 and meta["fit"]["member_seeds"] == [0, 1]
    assert [e["member"] for e in meta["log"]] == [0, 1] and meta["validation"]["loss"] > 0


def test_a_clearance_that_leaves_no_candidate_stops_the_plan_with_its_reason(mesh_file, tmp_path):
    out = tmp_path / "o"
    r = runner.invoke(app, ["plan", str(mesh_file), "--clearance", "100", "--out", str(out), "--json", "--order", "greedy", *PLAN, *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["views"] == 2 and summary["stop_reason"] == "clearance: no safe candidate"
    report = json.loads((out / "report.json").read_text())
    assert report["stop_reason"] == "clearance: no safe candidate"
    leg = json.loads((out / "poses.json").read_text())["views"][1]["leg"]
    assert set(leg) == {"length_m", "travel_s", "clearance_recon_m", "clearance_mesh_m"}
    # flown as a tour, legs that cannot keep the clearance are flown straight, in greedy order, and said so
    r = runner.invoke(app, ["plan", str(mesh_file), "--clearance", "100", "--out", str(tmp_path / "t"), *PLAN, *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    assert "cannot be reached" in (tmp_path / "t" / "report.md").read_text()


def test_candidates_file_replaces_the_shells(mesh_file, tmp_path):
    first = tmp_path / "first"
    r = runner.invoke(app, ["plan", str(mesh_file), "--max-views", "6", "--out", str(first), *PLAN, *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    poses = json.loads((first / "poses.json").read_text())
    r = runner.invoke(app, ["plan", str(mesh_file), "--candidates-file", str(first / "poses.json"), "--max-views", "6", "--out", str(tmp_path / "again"), *PLAN, *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    again = json.loads((tmp_path / "again" / "poses.json").read_text())
    chosen = {tuple(np.round(v["position"], 9)) for v in again["views"]}
    assert chosen == {tuple(np.round(v["position"], 9)) for v in poses["views"]}  # all six given views, nothing else
    r = runner.invoke(app, ["plan", str(mesh_file), "--candidates-file", str(first / "poses.json"), "--max-views", "7", "--out", str(tmp_path / "x"), *PLAN, *SMALL_ARGS])
    assert r.exit_code == 2 and "give 2 to 6" in r.stderr
    bad = tmp_path / "bad.json"
    for text, msg in (("{oops", "not valid JSON"), ("[]", "holds no poses"), ('[{"camera_to_world": [[1, 0], [0, 1]]}]', "4x4"), ('[{"camera_to_world": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]', "not rigid")):
        bad.write_text(text)
        r = runner.invoke(app, ["plan", str(mesh_file), "--candidates-file", str(bad), "--out", str(tmp_path / "x"), *PLAN, *SMALL_ARGS])
        assert r.exit_code == 2 and msg in r.stderr, (text, r.stderr)
    assert not (tmp_path / "x").exists()


def test_evaluate_time_budget_sweep(mesh_file, tmp_path):
    out = tmp_path / "sweep"
    r = runner.invoke(app, ["evaluate", str(mesh_file), "--policies", "coverage", "--time-budgets", "5,10", "--clearances", "0,1", "--out", str(out), *SMALL_ARGS])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "evaluate.json").read_text())
    assert {(e["time_s"], e["clearance_m"]) for e in doc["sweep"]} == {(5.0, 0.0), (5.0, 1.0), (10.0, 0.0), (10.0, 1.0)}
    for run in doc["runs"]:
        assert run["flight_s"] <= run["budget"]["time_s"] + 1e-6 or len(run["steps"]) == 2
    assert "Time-budget sweep" in (out / "evaluate.md").read_text()
    r = runner.invoke(app, ["evaluate", str(mesh_file), "--time-budgets", "0,10", "--out", str(tmp_path / "y"), *SMALL_ARGS])
    assert r.exit_code == 2 and "--time-budget" in r.stderr




def test_stage_members_reach_the_recipe_and_decide_their_stage(tmp_path):
    """train all --stage-members 2=1 adds a member fitted on the decisions at 2 views alone: the
    JSON records it, train fit with the same options on the recipe's dataset writes the same file,
    and the planner scores the third view with that member only."""
    import dataclasses

    import numpy as np

    from nbvplan.inference import NumpyVIN

    w = tmp_path / "all.safetensors"
    r = runner.invoke(app, ["train", "all", "--quick", "--workers", "1", "--out", str(tmp_path / "t"), "--weights", str(w), "--stage-members", "2=1"])
    assert r.exit_code == 0, r.output
    meta = json.loads(w.with_suffix(".json").read_text())
    assert meta["model"]["members"] == 2 and meta["model"]["member_stages"] == [[], [2]]
    assert list(meta["member_labels"][1]["stats"]) == ["2"]
    again = tmp_path / "fit.safetensors"
    r = runner.invoke(app, ["train", "fit", str(tmp_path / "t" / "dataset"), "--epochs", "1", "--out", str(again), "--stage-members", "2=1"])
    assert r.exit_code == 0, r.output
    assert again.read_bytes() == w.read_bytes()
    vin = NumpyVIN(w)
    rng = np.random.default_rng(0)
    grid, empty = rng.gamma(1.5, size=(9, 11, 32, 32)).astype(np.float32), rng.uniform(size=(9, 2)).astype(np.float32)
    third = vin.expected_rank(grid, empty, 2)  # member 1 alone
    vin.config = dataclasses.replace(vin.config, member_stages=((2,), ()))
    other = vin.expected_rank(grid, empty, 2)  # member 0 alone
    vin.config = dataclasses.replace(vin.config, member_stages=())
    assert np.allclose(vin.expected_rank(grid, empty, 2), (third + other) / 2) and not np.allclose(third, other)

    # train fit --add-to keeps those members and adds a member for the fourth view after them.
    grown = tmp_path / "grown.safetensors"
    dataset = str(tmp_path / "t" / "dataset")
    r = runner.invoke(app, ["train", "fit", dataset, dataset, "--add-to", str(w), "--stage-members", "3=1", "--epochs", "1", "--out", str(grown)])
    assert r.exit_code == 2 and "in two of the datasets" in r.stderr
    r = runner.invoke(app, ["train", "fit", dataset, "--add-to", str(w), "--stage-members", "3=1", "--labels", "remaining", "--epochs", "1", "--out", str(grown)])
    assert r.exit_code == 0, r.output
    meta = json.loads(grown.with_suffix(".json").read_text())
    assert meta["model"]["member_stages"] == [[], [2], [3]] and meta["added_to"]["members"] == 2 and meta["fit"]["member_seeds"] == [2]
    assert [m.get("target", "rri") for m in meta["member_labels"]] == ["rri", "rri", "remaining"]
    before, after = NumpyVIN(w), NumpyVIN(grown)
    assert np.array_equal(after.expected_rank(grid, empty, 2), third) and np.array_equal(after.expected_rank(grid, empty, 5), before.expected_rank(grid, empty, 5))
    assert not np.allclose(after.expected_rank(grid, empty, 3), before.expected_rank(grid, empty, 3))
    for opts, msg in (
        (["--add-to", str(w), "--out", str(w), "--force"], "is also --out"),
        (["--add-to", str(w), "--out", str(tmp_path / "g2.safetensors")], "nothing to add"),
        (["--add-to", str(w), "--hidden", "16", "--members", "1", "--out", str(tmp_path / "g2.safetensors")], "other network sizes"),
    ):
        r = runner.invoke(app, ["train", "fit", dataset, "--epochs", "1", *opts])
        assert r.exit_code == 2 and msg in r.stderr and not (tmp_path / "g2.safetensors").exists(), r.output
