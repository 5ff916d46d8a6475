import pytest

from nbvplan.errors import OutputExistsError
from nbvplan.io import output_dir


def test_failed_writes_leave_nothing(tmp_path):
    out = tmp_path / "res"
    with pytest.raises(RuntimeError):
        with output_dir(out, ("a.txt",), force=False) as tmp:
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
    with pytest.raises(OutputExistsError, match="--force"):
        with output_dir(out, ("a.txt",), force=False):
            pass
    with output_dir(out, ("a.txt",), force=True) as tmp:
        (tmp / "a.txt").write_text("2")
    assert (out / "a.txt").read_text() == "2" and (out / "notes.txt").read_text() == "mine"
