"""Bake a HIGH mesh's detail onto a LOW mesh's UV layout (``bumptool bake``); see docs/bake.md."""

from bumptool.bake.core import BakeResult, bake_arrays
from bumptool.bake.options import DEFAULT_MAPS

__all__ = ["DEFAULT_MAPS", "BakeResult", "bake_arrays"]
