import pytest

from nbvplan.errors import OutputExistsError
from nbvplan.io import output_dir


def test_failed_writes_leave_nothing(tmp_path):
    out = tmp_path / "res"
    with pytest.raises(RuntimeError), output_dir(out, ("a.txt",), force=False) as tmp:
        (tmp / "a.txt").write_text("half")
        raise RuntimeError("boom")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_existing_results_need_force_and_other_files_survive(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with output_dir(out, ("a.txt",), force=False) as tmp:
        (tmp / "a.txt").write_text("1")
    with pytest.raises(OutputExistsError, match="--force"), output_dir(out, ("a.txt",), force=False):
        pass
    with output_dir(out, ("a.txt",), force=True) as tmp:
        (tmp / "a.txt").write_text("2")
    assert (out / "a.txt").read_text() == "2" and (out / "notes.txt").read_text() == "mine"


def test_npz_writes_are_whole_or_absent(tmp_path):
    import numpy as np

    from nbvplan.io import write_npz_atomic

    p = tmp_path / "shard.npz"
    write_npz_atomic(p, {"a": np.arange(5), "b": np.ones((2, 3), np.float32)})
    with np.load(p) as d:
        assert sorted(d.files) == ["a", "b"] and d["a"].tolist() == [0, 1, 2, 3, 4]
    class Broken:  # fails after the first array is written
        def __array__(self, dtype=None, copy=None):
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        write_npz_atomic(p, {"a": np.arange(3), "bad": Broken()})
    with np.load(p) as d:  # the old file is untouched and no temporary file is left
        assert d["a"].tolist() == [0, 1, 2, 3, 4]
    assert [q.name for q in tmp_path.iterdir()] == ["shard.npz"]
