"""Every choice name bumptool accepts, written once. Imports nothing (the CLI's --help and the scene
parser read it without numpy).

Techniques come from one table, :data:`TECHNIQUE_TABLE`: its order is the contact sheet's, and each
technique has a fixed kernel id (:data:`TECHNIQUE_ID`). The family says what a technique reads:

``flat``      nothing but the base colour;
``height``    a height map (bump, emboss: derivatives of the height);
``normal``    a tangent-space normal map;
``parallax``  a packed normal + depth texture, one depth lookup (parallax, offset-limited);
``layered``   a packed texture marched in layers (steep, relief, pom, pom-zink);
``cone``      a packed texture marched by a cone step map (cone: Dummer's; relaxed-cone: Policarpo's);
``reference`` the exact ray-heightfield intersection (preview only).
"""

TECHNIQUE_TABLE = (
    ("flat", "flat", 0),
    ("bump", "height", 1),
    ("emboss", "height", 2),
    ("normal", "normal", 3),
    ("parallax", "parallax", 4),
    ("offset-limited", "parallax", 5),
    ("steep", "layered", 6),
    ("relief", "layered", 7),
    ("pom", "layered", 8),
    ("pom-zink", "layered", 9),
    ("cone", "cone", 11),
    ("relaxed-cone", "cone", 12),
    ("reference", "reference", 10),
)
"""(technique, family, kernel id) in the order of the contact sheet.

A kernel id is written here, not taken from the order, and is never renumbered or reused: numba
caches the preview's render kernel with the ids compiled in, and renews that cache only when the
kernel's own file changes, so a renumbered id would dispatch to the wrong technique from an old cache.
A new technique takes the next unused id wherever it goes in the table."""

TECHNIQUE_FAMILY = {name: family for name, family, _id in TECHNIQUE_TABLE}
TECHNIQUE_ID = {name: kernel_id for name, _family, kernel_id in TECHNIQUE_TABLE}
"""Technique -> the integer the preview's render kernel dispatches on."""

PREVIEW_TECHNIQUES = tuple(name for name, _family, _id in TECHNIQUE_TABLE)
"""What ``bumptool preview --techniques`` accepts (besides ``all``)."""
TECHNIQUES = tuple(name for name, family, _id in TECHNIQUE_TABLE if family != "reference")
"""Techniques a material (scene, bench) can ask for: the preview's, without ``reference``."""
LAYERED_TECHNIQUES = tuple(name for name, family, _id in TECHNIQUE_TABLE if family == "layered")
"""Techniques that march the relief in layers (their layer count is an option)."""
CONE_TECHNIQUES = tuple(name for name, family, _id in TECHNIQUE_TABLE if family == "cone")
"""Techniques that step by a cone map (baked on the fly, or ``bumptool preview --cone``)."""
PARALLAX_TECHNIQUES = tuple(name for name, family, _id in TECHNIQUE_TABLE
                            if family in ("parallax", "layered", "cone"))
"""Techniques that shift the UV and read a packed normal + depth texture."""
NORMAL_MAP_TECHNIQUES = ("normal",) + PARALLAX_TECHNIQUES
"""Techniques that shade with a tangent-space normal map (and so need tangents)."""
HEIGHT_ONLY_TECHNIQUES = tuple(name for name, family, _id in TECHNIQUE_TABLE if family == "height")
"""Techniques that read a height and no normal map (bump, emboss)."""
HEIGHT_TECHNIQUES = HEIGHT_ONLY_TECHNIQUES + PARALLAX_TECHNIQUES
"""Techniques that cannot work without a height (or depth) map; what ``bumptool gltf --technique`` records."""
DEFAULT_GLTF_TECHNIQUE = "pom"

LAYER_MODES = ("seed", "auto", "range")
"""Layer-count rules of the layered techniques: the seed's (min, max), ``auto`` from the ray length, a range."""
SHADINGS = ("seed", "blinn-phong")
"""Lighting models of the preview; a shading's index is its kernel id."""

KERNELS = ("central", "sobel", "scharr", "prewitt", "central4", "sobel5")
"""Height-derivative kernels: 3x3 central, sobel, scharr, prewitt; 5-tap central4 (4th order); 5x5 sobel5."""
DEFAULT_KERNEL = "sobel"
"""Chosen from the accuracy table in docs/accuracy.md: on 16-bit and float heights its mean error
is at most 0.0015 deg above the best 3-tap kernel's (all far below 8-bit output quantisation,
0.17 deg), and on 8-bit heights it has 40% less error than central differences."""
EDGE_MODES = ("wrap", "clamp", "mirror")
"""wrap = tile (default); clamp = repeat the edge texel; mirror = GL_MIRRORED_REPEAT."""
NORMAL_CONVENTIONS = ("opengl", "directx")
"""Normal-map green axis: OpenGL (+Y up the image) or DirectX (green negated)."""
ALPHA_MODES = ("depth", "height")
"""What a packed texture's alpha holds."""
CHANNELS = ("r", "g", "b", "a", "luma")
"""Channels a height can be read from."""
CHANNEL_CHOICES = ("auto",) + CHANNELS
"""``--channel`` / ``channel =``: ``auto`` picks the only channel, or the luma of RGB."""
OUTPUT_BITS = (8, 16, 32)
"""``--bits`` choices (each format allows a subset)."""

WEIGHTINGS = ("angle", "area")
"""Corner weightings of the tangent accumulation."""
DEFAULT_WEIGHTING = "angle"
UNWRAP_MODES = ("auto", "force", "never")
"""``auto`` unwraps a mesh without UVs, ``force`` always, ``never`` fails without UVs."""
UNWRAP_QUALITIES = ("fast", "balanced", "max")
"""``--quality`` of the xatlas unwrap (settings per name in ``bumptool.unwrap.QUALITY``)."""
DEFAULT_UNWRAP_QUALITY = "balanced"
PREVIEW_MODES = ("used", "all", "none")
"""Which techniques ``bumptool build`` previews per material."""

GLTF_SUFFIXES = (".glb", ".gltf")
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off") + GLTF_SUFFIXES
"""Mesh files bumptool reads."""
MESH_OUTPUT_SUFFIXES = GLTF_SUFFIXES + (".obj", ".ply")
"""Mesh files bumptool writes."""

BAKE_MAPS = ("normal", "height", "object-normal", "ao", "mask")
"""Maps ``bumptool bake --maps`` writes, in this order (files ``<name>.png``, '-' -> '_')."""

BENCH_SUBJECTS = ("normal", "io", "tangents", "unwrap", "parallax", "cone", "build", "bake", "gpu")
"""Every benchmark subject, in the order ``bumptool bench`` runs them (``bumptool/bench/<subject>.py``)."""

CONE_MODES = ("conservative", "relaxed")
"""Cone maps ``bumptool cone`` bakes: Dummer's conservative cones, or relaxed cones (Policarpo & Oliveira)."""
CONE_TECHNIQUE_MODE = {"cone": "conservative", "relaxed-cone": "relaxed"}
"""Cone technique -> the :data:`CONE_MODES` map it steps by (the preview, scene builds)."""
CONE_BITS = (8, 16)
"""Bits of a stored cone map (integer codes only)."""

DEFAULT_DEPTH = 0.05
"""Default relief depth, a fraction of the texture width (UV units). Here, not in ``conventions``,
so the CLI's option defaults are read without numpy."""
MAX_DEPTH = 1.0
"""Largest relief depth S any option accepts: a relief as deep as the texture is wide. The preview's exact
reference walks every texel the ray crosses (about S * W * tan(theta) cells), so a deeper relief would make
its cost, not its answer, run away."""

COMPRESS_KINDS = ("auto", "normal", "height", "packed", "color", "roughness", "data")
"""``bumptool compress --kind``: what a map holds (``auto``: its ``bumptool:kind``)."""
COMPRESS_FORMATS = ("auto", "bc5", "bc4", "bc7", "bc1", "bc3", "rg8", "rgba8", "r8", "r16")
"""``bumptool compress --format`` (colour takes the ``-srgb`` variant of bc1/bc3/bc7/rgba8)."""
COMPRESS_QUALITIES = UNWRAP_QUALITIES
"""``bumptool compress --quality``: block encoder effort, fastest first (the same three words as unwrap's)."""
ROUGHNESS_CHANNELS = ("auto", "r", "g", "b", "a")
"""``--roughness-channel``: ``auto`` is the only channel, or G (glTF metallicRoughness)."""
