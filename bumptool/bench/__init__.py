"""Benchmarks of run time against error: one subject module per area.

``bumptool bench`` (:mod:`bumptool.bench.runner`) runs the subject module
``bumptool/bench/<subject>.py`` of each subject in :data:`SUBJECTS`
(:data:`bumptool.names.BENCH_SUBJECTS`); a module that cannot be imported fails
its subject. Each subject module provides::

    SUBJECT = "normal"

    def sweep(*, quick: bool, progress=None) -> list[dict]:
        '''Run the sweep; call progress() once per finished row if given.'''

Each row is a JSON-safe dict with at least

``series`` : str
    One curve of the plot (a kernel, a technique, ...).
``setting`` : str
    Human label of the point ("2048 px, 16-bit").
``seconds`` : float
    Wall time of what the row measures.

and, unless it is a speed-only row (which then stays out of the error plots),

``error`` : float
    The subject's headline error, in ``error_unit``.
``error_unit`` : str
    "deg", "texels", "utilisation", ...

plus any other fields (``mpix_per_s``, ``p99``, ``fetches_per_px``, ...).
Numbers must be finite. ``quick=True`` finishes in under 10 s for one subject.

A subject module may also define ``PLOTS``, a list of extra figures beyond
the default error-against-seconds one, each a dict
``{"name": "tilt", "x": "tilt", "y": "error", "xlabel": ..., "ylabel": ...,
"aggregate": "mean" | None, "pareto": bool, "logx": bool | None, "logy": bool | None}``
(written as ``DIR/<subject>_<name>.png``).

Inputs are procedural (generated in memory or in a temp dir). This package
imports nothing heavy: subject code is imported only when it runs.
"""

from bumptool.names import BENCH_SUBJECTS as SUBJECTS

__all__ = ["SUBJECTS"]
