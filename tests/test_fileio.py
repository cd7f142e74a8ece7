"""Atomic output: a failed write leaves neither the output nor a temp file."""

from __future__ import annotations

import pytest

from bumptool.errors import BumptoolError
from bumptool.fileio import atomic_output, remove_stale_temps, temp_path_for, write_bytes_atomic


def test_success_replaces_existing_output(tmp_path):
    """An existing output is replaced, and no temp file remains."""
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_exception_leaves_nothing(tmp_path):
    """An error inside the block removes the temp file and keeps the old output."""
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_bytes(b"partial")
            raise RuntimeError("boom")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_temp_keeps_suffix_for_format_detection(tmp_path):
    """The temp name keeps the extension, so writers choose the right format."""
    assert temp_path_for(tmp_path / "n.png").suffix == ".png"
    assert temp_path_for(tmp_path / "n.png").parent == tmp_path


def test_missing_folder_is_a_named_error(tmp_path):
    """Writing into a folder that does not exist names the output path."""
    target = tmp_path / "nope" / "a.bin"
    with pytest.raises(BumptoolError) as e:
        write_bytes_atomic(target, b"x")
    assert str(target) in str(e.value)


def test_unwritable_folder_is_a_named_error(tmp_path, deny_writes):
    """A read-only folder (writes refused with PermissionError, as for root too) gives a clear error naming the
    output, not a traceback, and leaves nothing in it."""
    folder = tmp_path / "ro"
    folder.mkdir()
    deny_writes(folder)
    with pytest.raises(BumptoolError) as e:
        write_bytes_atomic(folder / "a.bin", b"x")
    assert str(folder / "a.bin") in str(e.value)
    assert list(folder.iterdir()) == []


def test_remove_stale_temps(tmp_path):
    """Temp files left by a killed writer are found and removed; real outputs are kept."""
    (tmp_path / "keep.png").write_bytes(b"x")
    stale = temp_path_for(tmp_path / "keep.png")
    stale.write_bytes(b"partial")
    assert remove_stale_temps(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.png"]
