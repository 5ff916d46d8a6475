"""scripts/validation_set.py: the unseen real meshes keep every folder's share."""

from .conftest import script_module


def test_validation_set_replaces_a_seen_mesh_from_its_own_folder(tmp_path):
    for folder, n in (("a", 12), ("b", 9), ("c", 15)):
        (tmp_path / folder).mkdir()
        for i in range(n):
            (tmp_path / folder / f"m{i:02d}.obj").write_text("v 0 0 0\n")
    pick = script_module("validation_set").unseen_real
    fresh = pick(tmp_path, 6, set())
    assert [p.parent.name for p in fresh] == ["a", "a", "b", "b", "c", "c"]
    seen = {str(fresh[0].resolve()), str(fresh[2].resolve())}  # one of "a", one of "b"
    again = pick(tmp_path, 6, seen)
    assert [p.parent.name for p in again] == ["a", "a", "b", "b", "c", "c"]
    assert len(set(again)) == 6 and not seen & {str(p.resolve()) for p in again}
    assert set(fresh) - set(again) == {fresh[0], fresh[2]}
