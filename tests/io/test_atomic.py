"""Atomic writes: the target is the old file or the whole new one, and a failed write leaves nothing."""

import os

import pytest

from coretray_cli.io.atomic import atomic_file, write_text_atomic


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "a.yaml"
    write_text_atomic(target, "old\n")
    with pytest.raises(RuntimeError):
        with atomic_file(target) as tmp:
            tmp.write_text("half of the new")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.yaml"]


def test_a_complete_write_replaces_the_file_readable_like_any_other(tmp_path):
    target = tmp_path / "b.csv"
    write_text_atomic(target, "old")
    write_text_atomic(target, "t,phi\n0,0\n")
    assert target.read_text() == "t,phi\n0,0\n"
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.csv"]
