"""Rays against the HIGH mesh through Intel Embree (``embreex``, the binding trimesh uses).

Embree finds which HIGH triangle a ray hits first (robust mode, float32, on
positions re-centred at a common origin so float32 keeps its digits); the hit
distance is then recomputed in float64 against that triangle's plane, and the
hit point's barycentrics in float64, so a bake is as exact as the mesh.

Queries are cut into fixed chunks of :data:`CHUNK` rays, so memory stays
bounded and the result does not depend on how the work is split.
"""

from __future__ import annotations

import time

import numpy as np

CHUNK = 1 << 20


class HighScene:
    """An Embree scene of a triangle mesh (the HIGH), with float64 refinement of hits.

    positions : (N, 3) float64 model units; faces : (F, 3) int; origin : (3,) the
    point subtracted before the float32 conversion (share it with the rays).
    ``rays`` counts every ray cast and ``seconds`` the time spent in Embree.
    """

    def __init__(self, positions, faces, origin):
        from bumptool.errors import BumptoolError

        try:
            from embreex import mesh_construction, rtcore_scene
        except ImportError as e:  # pragma: no cover - a dependency
            raise BumptoolError("bake needs embreex (Intel Embree): pip install embreex") from e
        self.origin = np.asarray(origin, dtype=np.float64)
        self.positions = np.ascontiguousarray(np.asarray(positions, dtype=np.float64) - self.origin)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        t0 = time.perf_counter()
        self._scene = rtcore_scene.EmbreeScene(robust=True)
        self._mesh = mesh_construction.TriangleMesh(self._scene, self.positions.astype(np.float32),
                                                    self.faces.astype(np.int32))
        self._planes = None
        self.rays = 0
        self.seconds = 0.0
        self.build_seconds = time.perf_counter() - t0

    def _face_planes(self):
        """(v0, e1, e2, e1 x e2) per face, float64 (made on first use: the compiled path does not need them)."""
        if self._planes is None:
            p, f = self.positions, self.faces
            v0 = p[f[:, 0]]
            e1, e2 = p[f[:, 1]] - v0, p[f[:, 2]] - v0
            self._planes = (v0, e1, e2, np.cross(e1, e2))
        return self._planes

    def raw_hits(self, origins, directions, tfar) -> tuple[np.ndarray, np.ndarray]:
        """Embree's answer as it is: ``(prim (R,) int64, -1 = miss; tfar (R,) float64)``, in chunks."""
        n = len(origins)
        prim = np.empty(n, np.int64)
        t = np.empty(n)
        tfar = np.broadcast_to(np.asarray(tfar, np.float64), (n,))
        for s in range(0, n, CHUNK):
            e = min(s + CHUNK, n)
            out = self._run(origins[s:e], directions[s:e], tfar[s:e])
            prim[s:e] = out["primID"]
            t[s:e] = out["tfar"]
        return prim, t

    def _run(self, origins, directions, tfar, query="INTERSECT"):
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        dist = np.array(np.broadcast_to(np.asarray(tfar, np.float32), (len(o),)), dtype=np.float32)
        t0 = time.perf_counter()
        if query == "OCCLUDED":
            out = self._scene.run(o, d, dists=dist, query="OCCLUDED")
        else:
            out = self._scene.run(o, d, dists=dist, output=1)
        self.seconds += time.perf_counter() - t0
        self.rays += len(o)
        return out

    def first_hit(self, origins, directions, tfar):
        """First hit along each ray: ``(prim, t)``; origins (R, 3) re-centred, directions (R, 3) unit.

        tfar : (R,) or scalar, the farthest distance searched. prim (R,) int64
        (-1 = miss); t (R,) float64, the distance recomputed in float64 against
        the hit triangle's plane (inf on a miss).
        """
        origins = np.asarray(origins, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        n = len(origins)
        prim = np.full(n, -1, np.int64)
        t = np.full(n, np.inf)
        tfar = np.broadcast_to(np.asarray(tfar, np.float64), (n,))
        for s in range(0, n, CHUNK):
            e = min(s + CHUNK, n)
            out = self._run(origins[s:e], directions[s:e], tfar[s:e])
            pid = out["primID"].astype(np.int64)
            hit = pid >= 0
            prim[s:e] = pid
            if hit.any():
                idx = np.flatnonzero(hit) + s
                pf = pid[hit]
                v0, _e1, _e2, normal = self._face_planes()
                nrm = normal[pf]
                den = np.einsum("ij,ij->i", nrm, directions[idx])
                num = np.einsum("ij,ij->i", nrm, v0[pf] - origins[idx])
                with np.errstate(divide="ignore", invalid="ignore"):
                    tt = num / den
                # a ray grazing its triangle's plane keeps Embree's distance
                bad = ~np.isfinite(tt) | (np.abs(den) < 1e-12 * np.sqrt(np.einsum("ij,ij->i", nrm, nrm)))
                tt = np.where(bad, out["tfar"][hit].astype(np.float64), tt)
                t[idx] = np.maximum(tt, 0.0)
        return prim, t

    def occluded(self, origins, directions, tfar) -> np.ndarray:
        """(R,) bool: True where the ray meets the mesh within ``tfar``."""
        origins = np.asarray(origins)
        n = len(origins)
        out = np.zeros(n, bool)
        tfar = np.broadcast_to(np.asarray(tfar, np.float64), (n,))
        for s in range(0, n, CHUNK):
            e = min(s + CHUNK, n)
            r = self._run(origins[s:e], directions[s:e], tfar[s:e], query="OCCLUDED")
            out[s:e] = np.asarray(r) >= 0
        return out

    def barycentrics(self, prim, points) -> np.ndarray:
        """(R, 2) float64 weights of corners 1 and 2 of triangle ``prim`` at ``points`` (re-centred), clamped."""
        v0, e1, e2, _n = self._face_planes()
        e1, e2 = e1[prim], e2[prim]
        q = np.asarray(points, np.float64) - v0[prim]
        d11 = np.einsum("ij,ij->i", e1, e1)
        d12 = np.einsum("ij,ij->i", e1, e2)
        d22 = np.einsum("ij,ij->i", e2, e2)
        q1 = np.einsum("ij,ij->i", q, e1)
        q2 = np.einsum("ij,ij->i", q, e2)
        det = d11 * d22 - d12 * d12
        det = np.where(det > 0, det, 1.0)
        b1 = (d22 * q1 - d12 * q2) / det
        b2 = (d11 * q2 - d12 * q1) / det
        b1 = np.clip(b1, 0.0, 1.0)
        b2 = np.clip(b2, 0.0, 1.0 - b1)
        return np.stack([b1, b2], axis=1)

