"""The figure script the docs' real-capture picture comes from runs on a small recorded folder."""

import numpy as np
from PIL import Image

from nbvplan.camera import Intrinsics, look_at
from nbvplan.capture.simulated import SimulatedSensor

from .conftest import box_mesh, merge, script_module


def test_capture_figure_draws_a_png(tmp_path):
    k = Intrinsics.from_fov(48, 36, 60.0)
    sensor = SimulatedSensor(merge(box_mesh((-1, -1, 0), (1, 1, 1.2)), box_mesh((-6, -6, -0.1), (6, 6, 0.0))))
    (tmp_path / "depth").mkdir()
    rows = []
    for i, a in enumerate(np.linspace(0, 2 * np.pi, 4, endpoint=False)):
        f = sensor.render(look_at([4 * np.cos(a), 4 * np.sin(a), 2.0], [0, 0, 0.5]), k)
        Image.fromarray(np.round(f.depth * 1000).astype(np.uint16)).save(tmp_path / "depth" / f"{i}.png")
        rows.append(" ".join(f"{x:.17g}" for x in f.pose[:3].ravel()))
    (tmp_path / "poses.txt").write_text("\n".join(rows) + "\n")
    out = tmp_path / "fig.png"
    script_module("capture_figure").main([str(tmp_path), "--poses", "poses.txt", "--intrinsics", f"{k.fx},{k.fy},{k.cx},{k.cy}",
                                          "--policy", "coverage", "--out", str(out)])
    with Image.open(out) as im:
        assert im.size[0] > 800 and im.size[1] > 400
