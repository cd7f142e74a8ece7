"""Bake a HIGH mesh's detail onto a LOW mesh's UV layout (``bumptool bake``); see docs/bake.md."""

from bumptool.bake.core import BakeResult, bake_arrays
from bumptool.bake.options import DEFAULT_MAPS, MAP_NAMES

__all__ = ["DEFAULT_MAPS", "MAP_NAMES", "BakeResult", "bake_arrays"]
