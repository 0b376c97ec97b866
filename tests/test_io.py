"""Files written whole or not at all (otofrl_lib.io): an error leaves the earlier file and no temporary one."""

import json

import pytest

from otofrl_lib import io


def test_a_failed_write_keeps_the_earlier_file_and_leaves_no_temporary_one(tmp_path):
    target = tmp_path / "deep" / "m.json"
    io.write_json_atomic(target, {"a": 1})
    with pytest.raises(TypeError, match="not JSON serialisable: object"):
        io.write_json_atomic(target, {"a": object()})
    assert json.loads(target.read_text()) == {"a": 1}
    with pytest.raises(RuntimeError, match="half written"), io.atomic_path(target) as tmp:
        tmp.write_text('{"a": ')
        raise RuntimeError("half written")
    assert json.loads(target.read_text()) == {"a": 1}
    assert sorted(p.name for p in target.parent.iterdir()) == ["m.json"]


def test_the_temporary_file_lies_beside_the_target_and_ends_with_the_suffix(tmp_path):
    with io.atomic_path(tmp_path / "a.gif", suffix=".tmp.gif") as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".a.gif.") and tmp.name.endswith(".tmp.gif")
        tmp.write_bytes(b"GIF89a")
    assert (tmp_path / "a.gif").read_bytes() == b"GIF89a" and not tmp.exists()


def test_read_json_names_the_path_of_a_missing_or_broken_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="none.json: not found"):
        io.read_json(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="bad.json: not valid JSON"):
        io.read_json(tmp_path / "bad.json")
    assert io.read_json(io.write_text_atomic(tmp_path / "ok.json", "[1, 2]")) == [1, 2]
