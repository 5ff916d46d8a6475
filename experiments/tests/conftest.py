"""The product tests' small meshes and scenes, and the experiment scripts imported as modules.

Run from the repository root: ``python -m pytest experiments/tests`` (not part of CI).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.append(str(Path(__file__).resolve().parents[1]))  # the scripts import their helpers as ``lab``

from tests.conftest import *  # noqa: F401,F403  (SMALL, box_mesh, rock and the scene fixtures)
from tests.conftest import script_module
from nbvplan.training import TrainAllConfig, train_all


def benchmark_module(name: str):
    """The experiment script ``experiments/<name>.py`` imported as a module."""
    return script_module(name, "experiments")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("train")
    bundle = train_all(TrainAllConfig(quick=True, workers=1), out, out / "vin.safetensors", command="test")
    return out, bundle
