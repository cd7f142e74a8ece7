"""Builds on a real Dask cluster (LocalCluster, 2 worker processes): identical bytes, shared-filesystem check, missing
extra."""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor

import pytest
from test_build_e2e import make_scene, outputs_of

from bumptool.errors import BumptoolError, UsageError
from bumptool.pipeline import build_scene

distributed = pytest.importorskip("distributed")
DASK_TEST_TIMEOUT = 120.0


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster with two worker processes on localhost, always shut down."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0", silence_logs=40) as c:
        yield c


def test_dask_build_is_byte_identical_to_local(cluster, tmp_path):
    """The same scene built through the cluster's workers and locally gives byte-identical outputs."""
    import os

    scene = make_scene(tmp_path)
    local = build_scene(scene, out_dir=tmp_path / "local", jobs=1, cache_dir=tmp_path / "c1")
    with ThreadPoolExecutor(1) as pool:  # bounded: a hung cluster fails the test instead of hanging it
        remote = pool.submit(build_scene, scene, out_dir=tmp_path / "dask", dask=cluster.scheduler_address,
                             cache_dir=tmp_path / "c2").result(timeout=DASK_TEST_TIMEOUT)
    assert local["ok"] and remote["ok"], remote["failed"]
    assert remote["executor"].startswith("dask ") and len(remote["ran"]) == len(remote["steps"])
    with distributed.Client(cluster.scheduler_address, timeout=10) as client:
        workers = set(client.run(os.getpid).values())
    pids = {s["pid"] for s in remote["steps"]}
    assert os.getpid() not in pids and pids <= workers
    assert outputs_of(tmp_path / "local") == outputs_of(tmp_path / "dask")


def test_dask_unshared_filesystem_is_refused(cluster, tmp_path, monkeypatch):
    """If a worker cannot see the inputs or the output folder, the build stops before any work."""
    import bumptool.pipeline.executors as ex

    scene = make_scene(tmp_path)
    monkeypatch.setattr(ex, "_paths_visible", lambda paths, token_file, token: [token_file])
    with pytest.raises(BumptoolError, match="shared with every worker"):
        build_scene(scene, dask=cluster.scheduler_address)
    assert not (tmp_path / "out" / "textures").exists()


def test_dask_bad_address_is_one_clear_error(tmp_path):
    """An address with no scheduler behind it is a clear error naming the address."""
    with pytest.raises(BumptoolError, match="cannot connect to the Dask scheduler") as info:
        from bumptool.pipeline.executors import DaskExecutor

        DaskExecutor("tcp://127.0.0.1:1", timeout=1.0)
    assert info.value.path == "tcp://127.0.0.1:1"


def test_missing_dask_extra_names_pip_command(tmp_path, monkeypatch, cli):
    """Without the Dask extra, --dask fails with the pip command that installs it (exit 2)."""
    scene = make_scene(tmp_path)
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(UsageError, match=r"pip install 'bumptool\[dask\]'"):
        build_scene(scene, dask="tcp://127.0.0.1:8786")
    r = cli("build", scene, "--dask", "tcp://127.0.0.1:8786")
    assert r.code == 2 and "pip install 'bumptool[dask]'" in r.err


def test_malformed_dask_address_is_one_line_usage_error(tmp_path):
    """A --dask address that is not host:port is one stderr line (no 'Exception ignored' traceback), exit 2."""
    import subprocess

    scene = make_scene(tmp_path)
    r = subprocess.run([sys.executable, "-m", "bumptool", "build", str(scene), "--dask", "notaurl"],
                       capture_output=True, text=True, timeout=DASK_TEST_TIMEOUT)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("bumptool: error: notaurl: ") and "Traceback" not in r.stderr
