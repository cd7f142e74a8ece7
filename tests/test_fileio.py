"""Checked, atomic output: a failed write leaves neither the output, nor a temp file, nor a new folder."""

from __future__ import annotations

import errno
import os
import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bumptool import fileio
from bumptool.errors import BumptoolError
from bumptool.fileio import (
    atomic_output,
    atomic_outputs,
    format_megabytes,
    is_temp_name,
    temp_path_for,
    write_bytes_atomic,
)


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
    with pytest.raises(RuntimeError), atomic_output(target) as tmp:
        tmp.write_bytes(b"partial")
        raise RuntimeError("boom")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_temp_keeps_suffix_and_is_recognised(tmp_path):
    """The temp name keeps the extension (writers pick the format by it) and is_temp_name knows it."""
    tmp = temp_path_for(tmp_path / "n.png")
    assert tmp.suffix == ".png" and tmp.parent == tmp_path
    assert is_temp_name(tmp) and is_temp_name(tmp.name)
    assert temp_path_for(tmp_path / "n.png") != tmp  # fresh each time
    assert is_temp_name(temp_path_for(tmp_path / "previews"))  # folders too


@pytest.mark.parametrize("name", [".notes.tmp-2024.txt", ".x.tmp-keep.glb", "n.png", "bumptool-partial-x.png",
                                  "x.bumptool-partial-0123456789abcdef.png"])
def test_user_names_are_not_temp_names(name):
    """Names a user may choose (including the old `.tmp-` pattern, or no leading dot) are not temps."""
    assert not is_temp_name(name)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.characters(blacklist_characters="/\x00", blacklist_categories=("Cs",)),
               min_size=1, max_size=40))
def test_every_temp_of_any_name_is_recognised(name):
    """For any file name, the temp made for it is a temp name and keeps its suffix (if it has one)."""
    from pathlib import Path

    if name in (".", ".."):
        return
    tmp = temp_path_for(Path("/x") / name)
    assert is_temp_name(tmp.name)
    if Path(name).suffix:
        assert tmp.suffix == Path(name).suffix


def test_missing_folder_is_a_named_error(tmp_path):
    """Writing into a folder that does not exist names the output path."""
    target = tmp_path / "nope" / "a.bin"
    with pytest.raises(BumptoolError) as e:
        write_bytes_atomic(target, b"x")
    assert str(target) in str(e.value)


def test_make_dirs_creates_and_a_failure_removes_them(tmp_path):
    """make_dirs creates missing folders; a failed write removes exactly the folders it created."""
    (tmp_path / "old").mkdir()
    target = tmp_path / "old" / "new" / "deeper" / "a.bin"
    with pytest.raises(RuntimeError), atomic_output(target, make_dirs=True) as tmp:
        assert tmp.parent.is_dir()
        raise RuntimeError("boom")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["old"]
    write_bytes_atomic(target, b"ok", make_dirs=True)
    assert target.read_bytes() == b"ok"


def test_failed_write_keeps_a_folder_another_write_uses(tmp_path):
    """Two writes into one new folder: the failing one does not remove it under the other."""
    folder = tmp_path / "new"
    inside = threading.Event()
    release = threading.Event()

    def good():
        with atomic_output(folder / "good.bin", make_dirs=True) as tmp:
            tmp.write_bytes(b"g")
            inside.set()
            release.wait(5)

    t = threading.Thread(target=good)
    t.start()
    inside.wait(5)
    with pytest.raises(RuntimeError), atomic_output(folder / "bad.bin", make_dirs=True):
        raise RuntimeError("boom")
    release.set()
    t.join()
    assert sorted(p.name for p in folder.iterdir()) == ["good.bin"]


def test_output_that_is_a_folder_is_refused(tmp_path):
    (tmp_path / "o.png").mkdir()
    with pytest.raises(BumptoolError, match="is a folder"):
        write_bytes_atomic(tmp_path / "o.png", b"x")


def test_several_outputs_commit_together(tmp_path):
    """atomic_outputs: when the second output fails, the first keeps its old bytes."""
    a, b = tmp_path / "o.gltf", tmp_path / "o.bin"
    a.write_bytes(b"old gltf")
    b.write_bytes(b"old bin")
    with pytest.raises(RuntimeError), atomic_outputs([a, b]) as (ta, tb):
        ta.write_bytes(b"new gltf")
        tb.write_bytes(b"new")
        raise RuntimeError("boom")
    assert (a.read_bytes(), b.read_bytes()) == (b"old gltf", b"old bin")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.bin", "o.gltf"]
    with atomic_outputs([a, b]) as (ta, tb):
        ta.write_bytes(b"new gltf")
        tb.write_bytes(b"new bin")
    assert (a.read_bytes(), b.read_bytes()) == (b"new gltf", b"new bin")


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT])
def test_full_disk_is_one_line_with_the_size(tmp_path, monkeypatch, code):
    """A write that fails with ENOSPC/EDQUOT: the one line, the size needed, nothing left behind."""
    real_write = os.write
    calls = []

    def short_then_full(fd, data):
        calls.append(len(data))
        if len(calls) == 1:
            return real_write(fd, bytes(data[:1000]))  # a short write first, as a nearly full disk gives
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(fileio.os, "write", short_then_full)
    target = tmp_path / "a.bin"
    with pytest.raises(BumptoolError) as e:
        write_bytes_atomic(target, bytes(2_500_000))
    assert str(e.value) == f"{target}: no space left on device (needed ~2.5 MB)"
    assert list(tmp_path.iterdir()) == []


def test_full_disk_at_fsync_is_the_same_line(tmp_path, monkeypatch):
    """Delayed allocation: the write succeeds, fsync reports ENOSPC; still the one line, nothing left."""
    def no_space(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fileio.os, "fsync", no_space)
    with pytest.raises(BumptoolError, match=r"no space left on device \(needed ~0.03 MB\)"):
        write_bytes_atomic(tmp_path / "a.bin", bytes(30_000))
    assert list(tmp_path.iterdir()) == []


def test_oserror_inside_a_writer_block_names_the_output(tmp_path):
    """A Python writer (trimesh, json) that meets ENOSPC inside the block gives the one line with a lower bound."""
    target = tmp_path / "m.glb"
    with pytest.raises(BumptoolError) as e, atomic_output(target) as tmp:
        tmp.write_bytes(bytes(200_000))
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
    assert str(e.value) == f"{target}: no space left on device (needed more than 0.2 MB)"
    assert list(tmp_path.iterdir()) == []


def test_writer_failed_probes_for_a_full_disk(tmp_path, monkeypatch):
    """A C writer's failure is the full-disk line only when the disk is really full."""
    tmp = tmp_path / "t.png"
    tmp.write_bytes(b"partial")
    err = fileio.writer_failed(tmp_path / "n.png", tmp, "Write error at position 7", 6_000_000)
    assert str(err) == f"{tmp_path / 'n.png'}: cannot write (Write error at position 7)"

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fileio.os, "write", full)
    err = fileio.writer_failed(tmp_path / "n.png", tmp, "Write error at position 7", 6_000_000)
    assert str(err) == f"{tmp_path / 'n.png'}: no space left on device (needed ~6.0 MB)"


@pytest.mark.parametrize("nbytes,text", [(21_000, "0.021"), (2_097_152, "2.1"), (6_291_456, "6.3"),
                                         (123_000_000, "123")])
def test_format_megabytes(nbytes, text):
    assert format_megabytes(nbytes) == text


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
