"""bumptool: prepare assets for bump, normal and parallax mapping.

The library comes first; ``bumptool.cli`` is a thin layer over it.
Heavy dependencies (OpenImageIO, numba, trimesh, xatlas, pymeshlab, dask)
are imported lazily by the modules that need them.
"""

__version__ = "0.1.0"

# numba's on-disk cache is placed when this import runs (bumptool.numba_cache), before any kernel
# module of the package imports numba.
from bumptool import numba_cache as _numba_cache  # noqa: E402, F401
