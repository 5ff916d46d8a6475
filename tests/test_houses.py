import numpy as np

from nbvplan.houses import generate_house


def test_same_seed_same_house_and_seeds_differ():
    a, b, c = generate_house(11), generate_house(11), generate_house(12)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert a.vertices.shape != c.vertices.shape or not np.array_equal(a.vertices, c.vertices)


def test_houses_rest_on_the_ground_centred():
    for seed in range(8):
        m = generate_house(seed)
        lo, hi = m.bounds
        assert abs(lo[2]) < 1e-9 and hi[2] > 2.5
        assert np.allclose((lo[:2] + hi[:2]) / 2, 0, atol=1e-6)
        assert 1000 < len(m.faces) < 20000


def _rays(mesh, origins, directions):
    """Hit distances ``(N,)`` of rays against ``mesh`` (inf for a miss), by Open3D's ray casting."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    rays = np.hstack([origins, directions]).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()


def test_same_seed_same_compound_and_layouts_differ():
    from nbvplan.houses import COMPOUNDS, generate_compound

    a, b = generate_compound(5), generate_compound(5)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    shapes = {generate_compound(5, layout).vertices.shape for layout in COMPOUNDS}
    assert len(shapes) == 3
    # the layout a seed draws, asked for by name, gives the same compound
    assert any(np.array_equal(a.vertices, generate_compound(5, layout).vertices) for layout in COMPOUNDS)
    assert generate_compound(3).vertices.shape != generate_house(3).vertices.shape


def test_compounds_rest_on_the_ground_centred_at_the_scale_of_a_farm():
    from nbvplan.houses import COMPOUNDS, generate_compound

    for seed in range(6):
        m = generate_compound(seed, COMPOUNDS[seed % 3])
        lo, hi = m.bounds
        assert abs(lo[2]) < 1e-9 and 5.0 < hi[2] < 16.0
        assert np.allclose((lo[:2] + hi[:2]) / 2, 0, atol=1e-6)
        assert 25.0 < max(hi[:2] - lo[:2]) < 70.0
        assert 500 < len(m.faces) < 40000


def _yard(mesh):
    """The middle ``(3,)`` of the ground that the sky sees in the central half of ``mesh``'s
    footprint (z = 0), and that share of the central half."""
    lo, hi = mesh.bounds
    mid, half = (lo + hi) / 2, (hi - lo) / 4
    xs, ys = np.meshgrid(np.linspace(mid[0] - half[0], mid[0] + half[0], 40), np.linspace(mid[1] - half[1], mid[1] + half[1], 40))
    top = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, hi[2] + 5.0)], axis=1)
    free = np.isinf(_rays(mesh, top, np.tile([0.0, 0.0, -1.0], (len(top), 1))))
    return np.array([*top[free, :2].mean(axis=0), 0.0]), free.mean()


def _level_hits(mesh, origin, n, elevation_deg=0.0):
    """How many of ``n`` rays from ``origin (3,)``, evenly spread in heading at ``elevation_deg``, meet ``mesh``."""
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    dirs = np.stack([np.cos(angles), np.sin(angles), np.full(n, np.tan(np.radians(elevation_deg)))], axis=1)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return int(np.isfinite(_rays(mesh, np.repeat([origin], n, axis=0), dirs)).sum())


def test_a_courtyard_is_closed_around_an_open_yard():
    """A courtyard farm's wings close round a yard that is open to the sky: from its middle, rays
    rising at 10 degrees meet a wing on nearly every heading (the gate passage aside), so only
    high views see into it."""
    from nbvplan.houses import generate_compound

    for seed in range(3):
        m = generate_compound(seed, "courtyard")
        centre, open_share = _yard(m)
        assert 0.1 < open_share < 0.9
        assert _level_hits(m, centre + [0, 0, 1.5], 32, 10.0) >= 29


def test_a_farmstead_has_buildings_around_its_yard():
    """Above its fence (3 m up), a level ray from a farmstead's yard meets a building on at least half the headings."""
    from nbvplan.houses import generate_compound

    for seed in range(3):
        m = generate_compound(seed, "farmstead")
        centre, _ = _yard(m)
        assert _level_hits(m, centre + [0, 0, 3.0], 64) >= 32


def test_an_unknown_layout_is_refused():
    import pytest

    from nbvplan.errors import InputError
    from nbvplan.houses import generate_compound

    with pytest.raises(InputError, match="farmstead"):
        generate_compound(0, "castle")
