"""bumptool: prepare assets for bump, normal and parallax mapping.

The library comes first; ``bumptool.cli`` is a thin layer over it.
Heavy dependencies (OpenImageIO, numba, trimesh, xatlas, pymeshlab, dask)
are imported lazily by the modules that need them.
"""

__version__ = "0.1.0"

# The one statement here that is not a re-export: numba's on-disk cache must be placed before any
# kernel module imports numba, and every kernel module is inside this package (bumptool.numba_cache).
from bumptool.numba_cache import configure as _configure_numba_cache  # noqa: E402

_configure_numba_cache()
