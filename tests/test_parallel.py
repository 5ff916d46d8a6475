import sys

import numpy as np
import pytest

from nbvplan.camera import Intrinsics, look_at
from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.parallel import keep_freed_memory

from .conftest import box_mesh


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keep_freed_memory_takes_on_glibc_and_leaves_results_alone():
    sensor = SimulatedSensor(box_mesh((-1, 3, -1), (1, 4, 1)))
    k = Intrinsics.from_fov(64, 48, 60.0)
    pose = look_at(np.zeros(3), np.array([0.2, 3.0, 0.1]))
    before = sensor.render(pose, k)
    assert keep_freed_memory()
    after = sensor.render(pose, k)
    assert np.array_equal(before.depth, after.depth) and np.array_equal(before.normals, after.normals)
