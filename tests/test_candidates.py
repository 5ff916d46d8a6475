import numpy as np
import pytest

from nbvplan.camera import Intrinsics
from nbvplan.candidates import ShellConfig, fibonacci_band, hemisphere_shells
from nbvplan.errors import InputError

K = Intrinsics.from_fov(64, 64, 60.0)


def test_default_set_is_120_views_on_3_shells_looking_at_the_centre():
    center = np.array([1.0, 2.0, 3.0])
    cs = hemisphere_shells(center, 4.0, K)
    assert len(cs) == 120
    assert np.bincount(cs.shell).tolist() == [40, 40, 40]
    offsets = cs.positions - center
    dist = np.linalg.norm(offsets, axis=1)
    for s, r in enumerate((1.5, 2.0, 2.5)):
        assert np.allclose(dist[cs.shell == s], r * 4.0)
    elev = np.degrees(np.arcsin(offsets[:, 2] / dist))
    assert elev.min() >= 10.0 - 1e-9 and elev.max() <= 80.0 + 1e-9
    forward = cs.poses[:, :3, 2]
    assert np.allclose(forward, -offsets / dist[:, None])
    assert np.allclose(cs.targets, center)


def test_lattice_is_evenly_spread():
    d = fibonacci_band(40, 10, 80)
    cos = np.clip(d @ d.T, -1, 1)
    np.fill_diagonal(cos, -1)
    nearest = np.degrees(np.arccos(cos.max(axis=1)))
    # Equal-area spacing: nearest-neighbour angles vary by less than a factor of two.
    assert nearest.max() < 2.0 * nearest.min()
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)


def test_custom_layout_and_errors():
    cs = hemisphere_shells(np.zeros(3), 1.0, K, ShellConfig(count=10, shells=2, radii=(2.0, 3.0), min_elevation_deg=20, max_elevation_deg=60))
    assert len(cs) == 10 and np.bincount(cs.shell).tolist() == [5, 5]
    with pytest.raises(InputError, match="radii"):
        hemisphere_shells(np.zeros(3), 1.0, K, ShellConfig(radii=(0.5, 2.0, 2.5)))
    with pytest.raises(InputError, match="elevation"):
        hemisphere_shells(np.zeros(3), 1.0, K, ShellConfig(min_elevation_deg=50, max_elevation_deg=40))
    with pytest.raises(InputError, match="shells"):
        hemisphere_shells(np.zeros(3), 1.0, K, ShellConfig(count=2, shells=3))
