"""The bad-input corpus: every case is one ``error:`` line on stderr, exit 2, no traceback, nothing
written, and answered before torch or Open3D is imported.

The cases run in one fresh Python process (so that ``sys.modules`` starts without torch), each
through the CLI in-process; the process reports, per case, the exit code, the output lines, the
heavy modules it imported and whether anything appeared under the scratch folder.
"""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HOUSE = str(ROOT / "examples" / "house.obj")


def _cases(tmp: Path) -> list[list[str]]:
    (tmp / "afile").write_text("x")
    (tmp / "flat.obj").write_text("v 0 0 0\nv 1 0 0\n")
    done = tmp / "done"
    done.mkdir()
    (done / "poses.json").write_text("{}")
    frames = tmp / "frames"
    frames.mkdir()
    gl = np.eye(4).tolist()
    (frames / "transforms.json").write_text(json.dumps({"fl_x": 10, "fl_y": 10, "cx": 4, "cy": 4, "w": 8, "h": 8,
                                                        "frames": [{"depth_file_path": "d.npy", "transform_matrix": gl}]}))
    depth_only = tmp / "depth_only" / "depth"
    depth_only.mkdir(parents=True)
    from PIL import Image

    Image.fromarray(np.full((8, 8), 1500, dtype=np.uint16)).save(depth_only / "1.png")
    out = str(tmp / "new_out")
    return [
        ["plan", str(tmp / "missing.obj"), "--out", out],
        ["plan", str(tmp / "flat.obj"), "--out", out],
        ["plan", str(done), "--out", out],  # a folder given as the mesh
        ["plan", HOUSE, "--out", "/proc/nbvplan_x"],
        ["plan", HOUSE, "--out", str(tmp / "afile" / "sub")],
        ["plan", HOUSE, "--out", str(tmp / "afile")],
        ["plan", HOUSE, "--out", str(done)],
        ["plan", HOUSE, "--seed", "abc", "--out", out],
        ["plan", HOUSE, "--max-views", "abc", "--out", out],
        ["plan", HOUSE, "--max-views", "1", "--out", out],
        ["plan", HOUSE, "--up", "sideways", "--out", out],
        ["plan", HOUSE, "--policy", "nope", "--out", out],
        ["plan", HOUSE, "--weights", str(tmp / "none.safetensors"), "--out", out],
        ["plan", HOUSE, "--candidates-file", str(tmp / "none.json"), "--out", out],
        ["plan", HOUSE, "--save-frames", "/proc/nbvplan_x", "--out", out],
        ["plan", HOUSE, "--max-veiws", "5", "--out", out],
        ["plan", HOUSE, "--export", "kml", "--out", out],
        ["plan", HOUSE, "--clearance", "-1", "--out", out],
        ["plan", HOUSE, "--fly", "anywhere", "--out", out],
        ["plan", HOUSE, "--fly", "known-free", "--order", "tour", "--out", out],
        ["plan", HOUSE, "--fly", "known-free", "--budget-mode", "tour", "--out", out],
        ["plan", HOUSE, "--scene", "inside", "--out", out],
        ["plan", HOUSE, "--scene", "interior", "--standoff", "-1", "--out", out],
        ["evaluate", str(tmp / "missing.obj"), "--out", out],
        ["evaluate", HOUSE, "--out", "/proc/nbvplan_x"],
        ["evaluate", HOUSE, "--policies", "vin,nope", "--out", out],
        ["evaluate", HOUSE, "--seeds", "a,b", "--out", out],
        ["next", str(tmp / "missing")],
        ["next", str(tmp / "afile")],
        ["next", str(tmp / "depth_only")],
        ["next", str(tmp / "depth_only"), "--poses", str(tmp / "none.txt"), "--intrinsics", "8,8,3.5,3.5"],
        ["next", str(tmp / "depth_only"), "--up", "sideways"],
        ["next", str(tmp / "depth_only"), "--roi", "1,2,3"],
        ["next", str(tmp / "depth_only"), "--cloud", "/proc/nbvplan_x/c.ply"],
        ["next", str(tmp / "depth_only"), "--top", "abc"],
        ["capture", HOUSE, "--out", "/proc/nbvplan_x", "--base-views"],
        ["capture", str(tmp / "missing.obj"), "--out", out, "--base-views"],
        ["capture", HOUSE, "--out", out],
        ["capture", HOUSE, "--out", str(frames), "--base-views"],
        ["generate", "houses", "--count", "0", "--out", out],
        ["generate", "rooms", "--count", "0", "--out", out],
        ["generate", "rooms", "--furniture", str(tmp / "missing.obj"), "--out", out],
        ["next", str(tmp / "depth_only"), "--scene", "outside"],
        ["next", str(tmp / "depth_only"), "--standoff", "-2"],
        ["train", "fit", "--epochs", "abc"],
        ["train", "fit", str(tmp), "--val-every", "-1", "--out", str(tmp / "w.safetensors")],
        ["train", "all", "--val-every", "-1", "--out", out, "--weights", str(tmp / "w.safetensors")],
    ]


_RUNNER = textwrap.dedent('''
    import json, os, sys
    from typer.testing import CliRunner
    from nbvplan.cli import app
    cases, scratch = json.loads(sys.argv[1]), sys.argv[2]
    def tree():
        return sorted(os.path.join(d, f) for d, _, fs in os.walk(scratch) for f in fs + [""])
    for args in cases:
        before = tree()
        r = CliRunner().invoke(app, args)
        heavy = [m for m in ("torch", "open3d") if m in sys.modules]
        print(json.dumps({"args": args, "code": r.exit_code, "stderr": r.stderr, "stdout": r.stdout,
                          "heavy": heavy, "written": sorted(set(tree()) - set(before))}))
''')


def test_every_bad_input_is_one_line_exit_2_fast_and_writes_nothing(tmp_path):
    cases = _cases(tmp_path)
    run = subprocess.run([sys.executable, "-c", _RUNNER, json.dumps(cases), str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    results = [json.loads(line) for line in run.stdout.splitlines() if line.startswith("{")]
    assert len(results) == len(cases)
    bad = []
    for r in results:
        lines = r["stderr"].strip().splitlines()
        ok = (r["code"] == 2 and len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in r["stderr"]
              and not r["stdout"].strip() and not r["heavy"] and not r["written"])
        if not ok:
            bad.append(r)
    assert not bad, "\n".join(json.dumps(b)[:600] for b in bad)
