"""scripts/sample_meshes.py --per-folder: the asked count per folder, excluded meshes skipped."""

import json

import pytest

from .conftest import script_module


def test_per_folder_sample_skips_excluded_meshes(tmp_path):
    for folder, n in (("a", 12), ("b", 9)):
        (tmp_path / folder).mkdir()
        for i in range(n):
            (tmp_path / folder / f"m{i:02d}.obj").write_text("v 0 0 0\n")
    mod = script_module("sample_meshes")
    fresh = mod.per_folder_sample(tmp_path, {"a": 4, "b": 2}, 0, set())
    assert [p.name for p in fresh] == ["m00.obj", "m03.obj", "m06.obj", "m09.obj", "m00.obj", "m04.obj"]
    # a weights JSON and a path list both exclude; an excluded pick moves to its folder's next file
    (tmp_path / "w.json").write_text(json.dumps({"data": {"meshes": {str(tmp_path / "a" / "m03.obj"): {}}}}))
    (tmp_path / "list.txt").write_text(f"{tmp_path / 'a' / 'm04.obj'} {tmp_path / 'b' / 'm00.obj'}\n")
    seen = mod.excluded([tmp_path / "w.json", tmp_path / "list.txt"])
    assert len(seen) == 3
    again = mod.per_folder_sample(tmp_path, {"a": 4, "b": 2}, 0, seen)
    assert [p.name for p in again] == ["m00.obj", "m05.obj", "m06.obj", "m09.obj", "m01.obj", "m04.obj"]
    assert not seen & {str(p.resolve()) for p in again}
    with pytest.raises(SystemExit, match="only 9 meshes"):
        mod.per_folder_sample(tmp_path, {"b": 10}, 0, set())


def test_per_folder_all_takes_every_mesh_not_excluded(tmp_path):
    (tmp_path / "a").mkdir()
    for i in range(5):
        (tmp_path / "a" / f"m{i:02d}.obj").write_text("v 0 0 0\n")
    mod = script_module("sample_meshes")
    seen = {str((tmp_path / "a" / "m01.obj").resolve()), str((tmp_path / "a" / "m03.obj").resolve())}
    every = mod.per_folder_sample(tmp_path, {"a": None}, 2, seen)
    assert [p.name for p in every] == ["m00.obj", "m02.obj", "m04.obj"]
    # the same set as asking for exactly the free count
    assert sorted(mod.per_folder_sample(tmp_path, {"a": 3}, 0, seen)) == every
