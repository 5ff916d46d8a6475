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
