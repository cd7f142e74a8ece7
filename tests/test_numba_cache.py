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
import time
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


def _writable_copy(base: Path) -> Path:
    site = base / "site"
    shutil.copytree(Path(bumptool.__file__).parent, site / "bumptool",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return site


def test_subpackages_left_out_of_the_stamp_define_no_kernel():
    """The stamp may leave out cli/pipeline/gltf/meshio only because no kernel lives there (and no module
    of theirs is imported by a kernel module)."""
    from bumptool.numba_cache import NO_KERNEL_PACKAGES, PACKAGE_DIR

    for sub in NO_KERNEL_PACKAGES:
        for path in (PACKAGE_DIR / sub).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            assert "njit" not in text and "numba.jit" not in text and "vectorize" not in text, path
    for path in PACKAGE_DIR.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if "njit" in text:
            for sub in NO_KERNEL_PACKAGES:
                assert f"from bumptool.{sub}" not in text and f"import bumptool.{sub}" not in text, (path, sub)


@pytest.mark.slow
def test_a_change_to_another_module_of_the_kernels_recompiles_them(tmp_path):
    """numba checks only a kernel's own file. Editing another module the kernels depend on (names.py here)
    starts a new cache folder, so the kernel is compiled again (NUMBA_DEBUG_CACHE: saved, loaded, saved
    again); a folder of an older stamp is removed once idle for an hour, never while fresh."""
    site = _writable_copy(tmp_path)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.update({"PYTHONPATH": str(site), "PYTHONDONTWRITEBYTECODE": "1", "NUMBA_DEBUG_CACHE": "1"})

    def run() -> str:
        res = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600,
                             cwd=str(tmp_path), check=False)
        assert res.returncode == 0, res.stderr
        return res.stdout + res.stderr

    base = site / "bumptool" / "__pycache__" / "numba"
    first = run()
    assert "data saved to" in first and str(base) in first
    second = run()
    assert "data loaded from" in second and "data saved to" not in second
    (folder_a,) = [p for p in base.iterdir() if p.name.startswith("src-")]
    with open(site / "bumptool" / "names.py", "a", encoding="utf-8") as f:
        f.write("\n# edited\n")
    third = run()
    assert "data saved to" in third, third[-2000:]
    folders = sorted(p.name for p in base.iterdir())
    assert len(folders) == 2 and folder_a.name in folders  # the fresh older folder is kept
    two_hours_ago = time.time() - 7200
    os.utime(folder_a, (two_hours_ago, two_hours_ago))
    fourth = run()
    assert "data loaded from" in fourth and "data saved to" not in fourth
    assert not folder_a.exists() and len(list(base.iterdir())) == 1
