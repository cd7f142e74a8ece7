"""The bake's defaults (import-free, for the CLI's --help); the map names are :data:`bumptool.names.BAKE_MAPS`."""

DEFAULT_MAPS = ("normal", "height", "mask")
DEFAULT_SIZE = 1024
DEFAULT_SAMPLES = 1
DEFAULT_AO_RAYS = 16
DEFAULT_DISTANCE_FRACTION = 0.05
"""Without --max-distance or --cage, rays search this fraction of the LOW's bounding-box diagonal."""
AO_DISTANCE_FRACTION = 0.1
"""AO rays reach this fraction of the LOW's bounding-box diagonal."""
MAX_SIZE = 16384
