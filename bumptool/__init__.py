"""bumptool: prepare assets for bump, normal and parallax mapping.

The library comes first; ``bumptool.cli`` is a thin layer over it.
Heavy dependencies (OpenImageIO, numba, trimesh, xatlas, pymeshlab, dask)
are imported lazily by the modules that need them.
"""

__version__ = "0.1.0"
