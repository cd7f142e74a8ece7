"""numba's on-disk cache from a read-only install (bumptool.numba_cache).

The package is copied into a folder made read-only (mode 0555/0444; as root
the child runs without CAP_DAC_OVERRIDE, through util-linux's setpriv, so
the modes hold for it too). The
truth is numba's own account (NUMBA_DEBUG_CACHE): the first run saves the
kernel under the user cache folder, the second loads it from there, and
nothing is written beside the read-only sources.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import bumptool

DROP_DAC = ["setpriv", "--inh-caps=-dac_override,-dac_read_search",
            "--bounding-set=-dac_override,-dac_read_search"]
SCRIPT = ("import numpy as np; from bumptool.heightfield import height_to_normal_codes; "
          "import numba; "  # after bumptool (which places the cache); loaded, numba's kernel runs rather than numpy's
          "print(height_to_normal_codes(np.zeros((8, 8), np.float32), bits=8).sum())")


def _read_only_copy(base: Path) -> Path:
    site = base / "site"
    shutil.copytree(Path(bumptool.__file__).parent, site / "bumptool",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for root, _dirs, files in os.walk(site):
        for f in files:
            os.chmod(os.path.join(root, f), 0o444)
        os.chmod(root, 0o555)
    return site


def _run(site: Path, env_extra: dict[str, str]) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.update({"PYTHONPATH": str(site), "PYTHONDONTWRITEBYTECODE": "1", "NUMBA_DEBUG_CACHE": "1", **env_extra})
    prefix = DROP_DAC if os.getuid() == 0 else []
    return subprocess.run([*prefix, sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True,
                          timeout=600, cwd=str(site), check=False)


def _check_read_only(site: Path) -> None:
    """The copy must really refuse writes to the child (else the test would prove nothing)."""
    prefix = DROP_DAC if os.getuid() == 0 else []
    probe = subprocess.run([*prefix, "touch", str(site / "bumptool" / "probe")], capture_output=True, check=False)
    assert probe.returncode != 0, "the read-only copy is writable: cannot test a read-only install here"


@pytest.mark.slow
def test_read_only_install_caches_under_the_user_cache_dir():
    """Run 1 saves the kernels under HOME/.cache/bumptool/numba, run 2 loads them; the sources stay untouched."""
    base = Path(tempfile.mkdtemp(prefix="bumptool-ro-"))
    try:
        os.chmod(base, 0o755)
        site = _read_only_copy(base)
        home = base / "home"
        home.mkdir()
        _check_read_only(site)
        first = _run(site, {"HOME": str(home)})
        assert first.returncode == 0, first.stderr
        cache = home / ".cache" / "bumptool" / "numba"
        assert "data saved to" in first.stdout + first.stderr
        assert list(cache.rglob("*.nbi")), "no cache index written under the user cache folder"
        second = _run(site, {"HOME": str(home)})
        assert second.returncode == 0, second.stderr
        log = second.stdout + second.stderr
        assert "data loaded from" in log and "data saved to" not in log, log[-2000:]
        assert str(cache) in log
        assert not list(site.rglob("__pycache__")), "something was written beside the read-only sources"
    finally:
        shutil.rmtree(base, ignore_errors=True)


@pytest.mark.slow
def test_read_only_home_falls_back_to_the_temp_dir():
    """With HOME read-only too, the kernels go to <tempdir>/bumptool-numba-<uid> and bumptool still runs."""
    base = Path(tempfile.mkdtemp(prefix="bumptool-ro-"))
    try:
        os.chmod(base, 0o755)
        site = _read_only_copy(base)
        home = base / "home-ro"
        home.mkdir(mode=0o555)
        tmp = base / "tmp"
        tmp.mkdir()
        _check_read_only(site)
        res = _run(site, {"HOME": str(home), "TMPDIR": str(tmp)})
        assert res.returncode == 0, res.stderr
        assert list((tmp / f"bumptool-numba-{os.getuid()}").rglob("*.nbi"))
    finally:
        shutil.rmtree(base, ignore_errors=True)
