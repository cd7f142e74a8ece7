"""Scene builds: only what the scene needs, cached and incremental, in parallel or on Dask.

``bumptool build SCENE.toml`` (:mod:`bumptool.cli.build`) calls
:func:`build_scene`. The pieces, one concept each:

* :mod:`~bumptool.build.scene` - TOML -> validated :class:`~bumptool.build.scene.Scene`;
* :mod:`~bumptool.build.plan` - the DAG of steps, each with why it is needed;
* :mod:`~bumptool.build.cache` - step keys, build state, the shareable cache;
* :mod:`~bumptool.build.executors` - serial, local pool, Dask;
* :mod:`~bumptool.build.steps` - each step kind calls one file-level operation;
* :mod:`~bumptool.build.runner` - scheduling, failures and the report.

Nothing here imports numpy or the operations until a step runs, so a no-op
rebuild costs little more than interpreter start-up. See docs/scene.md.
"""

from bumptool.build.runner import build_scene
from bumptool.build.scene import TECHNIQUES, SceneError, load_scene

__all__ = ["build_scene", "load_scene", "SceneError", "TECHNIQUES"]
