"""report.html opens in a real headless Chromium with its plots and its 3D view present."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from nbvplan.cli import app

from .conftest import fenced_block, rock

runner = CliRunner()
SMALL = ["--width", "64", "--height", "64", "--candidates", "24", "--quiet"]


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if exe is None:
        if os.environ.get("NBVPLAN_REQUIRE_BROWSER"):
            pytest.fail("NBVPLAN_REQUIRE_BROWSER is set but no Chromium is installed (apt-get install chromium)")
        pytest.skip("no Chromium on this machine (apt-get install chromium)")
    return exe


def _dom(page: Path, tmp_path: Path) -> str:
    """The page's DOM after its scripts ran, from headless Chromium (software WebGL)."""
    r = subprocess.run(
        [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
         f"--user-data-dir={tmp_path / 'chrome'}", "--virtual-time-budget=15000", "--dump-dom", page.resolve().as_uri()],
        capture_output=True, text=True, timeout=180,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return re.sub(r"<script\b[^>]*>.*?</script>", "", r.stdout, flags=re.S)  # the page, not plotly.js's source


def test_plan_report_shows_the_3d_view_and_plots(tmp_path):
    mesh = tmp_path / "block.ply"
    fenced_block().to_trimesh().export(str(mesh))
    out = tmp_path / "plan"
    r = runner.invoke(app, ["plan", str(mesh), "--policy", "coverage", "--max-views", "5", "--out", str(out), *SMALL])
    assert r.exit_code == 0, r.output
    page = out / "report.html"
    text = page.read_text()
    assert "http://" not in text.split("<script>")[0] and "src=\"http" not in text  # no network
    dom = _dom(page, tmp_path)
    assert 'data-images-ok="yes"' in dom
    assert 'class="plot-container plotly"' in dom  # plotly drew the 3D view
    assert 'class="gl-container"' in dom and "<canvas" in dom  # with WebGL
    assert "WebGL is not supported" not in dom
    assert "camera path" in dom and "<td>nbv</td>" in dom  # legend and step table


def test_evaluate_report_shows_tables_and_plots(tmp_path):
    meshes = tmp_path / "meshes"
    for cat, m in (("rocks", rock(0)), ("blocks", fenced_block())):
        (meshes / cat).mkdir(parents=True)
        m.to_trimesh().export(str(meshes / cat / f"{m.name}.ply"))
    out = tmp_path / "eval"
    r = runner.invoke(app, ["evaluate", str(meshes), "--policies", "coverage,random", "--max-views", "4", "--out", str(out), *SMALL])
    assert r.exit_code == 0, r.output
    for name in ("chamfer_cm", "coverage", "f1", "by_category"):
        assert (out / "plots" / f"{name}.png").stat().st_size > 1000
    dom = _dom(out / "report.html", tmp_path)
    assert 'data-images-ok="yes"' in dom and 'data-images="4"' in dom
    assert 'id="plot-chamfer_cm"' in dom and 'id="plot-by_category"' in dom
    assert "<th>coverage</th>" in dom and "rocks: Chamfer distance" in dom
