"""Compiled kernels for :mod:`bumptool.tangents` (numba, cache=True): MikkTSpace's neighbours, groups and
tangent spaces, step by step as in Mikkelsen's ``mikktspace.c`` (BuildNeighborsFast, Build4RuleGroups with
AssignRecur, GenerateTSpaces with EvalTspace, DegenEpilogue). The per-group sums stream over corners in
order; only a group that may hold two opposite frames is split into sub-groups one by one.

Everything works on the *good* triangles (no two equal positions), in their input order, with welded
vertex indices. Loops are sequential: deterministic, and the order MikkTSpace visits in (its only order
dependency, which group a triangle without a UV mapping joins first, is kept).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from bumptool._tangent_kernels import corner_angle, project, rows_equal


@numba.njit(cache=True, nogil=True)
def edge_order(wf, n_vert, order_out):
    """order_out (3G,): the edges f * 3 + e of wf (G, 3) sorted by (min vertex, max vertex, f), as MikkTSpace
    sorts them: a stable counting sort on the min vertex, then an insertion sort on the max vertex within
    each (valence-sized) bucket."""
    ne = 3 * wf.shape[0]
    count = np.zeros(n_vert + 1, np.int64)
    for c in range(ne):
        a = wf[c // 3, c % 3]
        b = wf[c // 3, (c % 3 + 1) % 3]
        count[min(a, b) + 1] += 1
    for v in range(n_vert):
        count[v + 1] += count[v]
    start = count.copy()
    hi = np.empty(ne, np.int64)
    for c in range(ne):
        a = wf[c // 3, c % 3]
        b = wf[c // 3, (c % 3 + 1) % 3]
        k = count[min(a, b)]
        count[min(a, b)] += 1
        order_out[k] = c
        hi[k] = max(a, b)
    for v in range(n_vert):
        for i in range(start[v] + 1, start[v + 1]):
            x = order_out[i]
            h = hi[i]
            j = i - 1
            while j >= start[v] and hi[j] > h:
                order_out[j + 1] = order_out[j]
                hi[j + 1] = hi[j]
                j -= 1
            order_out[j + 1] = x
            hi[j + 1] = h


@numba.njit(cache=True, nogil=True)
def neighbours(wf, order, nb_out):
    """nb_out[f, e] = the triangle across edge e (wf[f, e] -> wf[f, (e + 1) % 3]) of triangle f, or -1.

    wf (G, 3) welded corners; order (3G,) the edges f * 3 + e sorted by (min vertex, max vertex, f)
    (MikkTSpace sorts the same keys). An edge is paired with the first later unpaired edge of the same
    vertex pair that runs the other way, so only consistently wound neighbours are joined.
    """
    ne = order.shape[0]
    for i in range(ne):
        ea = order[i]
        f = ea // 3
        e = ea % 3
        if nb_out[f, e] != -1:
            continue
        a = wf[f, e]
        b = wf[f, (e + 1) % 3]
        lo = min(a, b)
        hi = max(a, b)
        j = i + 1
        while j < ne:
            eb = order[j]
            t = eb // 3
            e2 = eb % 3
            a2 = wf[t, e2]
            b2 = wf[t, (e2 + 1) % 3]
            if min(a2, b2) != lo or max(a2, b2) != hi:
                break
            if a2 == b and b2 == a and nb_out[t, e2] == -1:
                nb_out[f, e] = t
                nb_out[t, e2] = f
                break
            j += 1


@numba.njit(cache=True, nogil=True, inline="always")
def _corner_at(wf, f, v):
    """The corner (0, 1 or 2) of triangle f of wf (G, 3) at welded vertex v (0 when v is not a corner)."""
    if wf[f, 1] == v:
        return 1
    if wf[f, 2] == v:
        return 2
    return 0


@numba.njit(cache=True, nogil=True)
def groups(wf, nb, usable, orient, group_of, group_rep, group_orient, visit_face, group_start):
    """MikkTSpace's Build4RuleGroups: per corner the group (fan of one orientation around a welded vertex).

    usable (G,) bool (MikkTSpace: not GROUP_WITH_ANY); orient (G,) bool, updated in place for unusable
    triangles, which take the orientation of the first group that reaches them. group_of (G, 3) int64 set
    to -1 by the caller, filled with group ids (-1: a corner no group reached). Per group: group_rep
    (vertex), group_orient, and its triangles visit_face[group_start[g]:group_start[g + 1]] in visiting
    order. Returns the number of groups.
    """
    n_tri = wf.shape[0]
    stack = np.empty(2 * n_tri + 2, np.int64)
    n_groups = 0
    n_visit = 0
    for f in range(n_tri):
        if not usable[f]:
            continue
        for i in range(3):
            if group_of[f, i] != -1:
                continue
            g = n_groups
            n_groups += 1
            v = wf[f, i]
            group_rep[g] = v
            group_orient[g] = orient[f]
            group_start[g] = n_visit
            # AssignRecur from f (whose corner at v is i: a good triangle's welded vertices differ): a triangle
            # joins, then its left neighbour around v is visited before its right one (a stack: right pushed first)
            stack[0] = f
            top = 1
            while top > 0:
                top -= 1
                t = stack[top]
                k = _corner_at(wf, t, v)
                if group_of[t, k] != -1:
                    continue
                if not usable[t] and group_of[t, 0] == -1 and group_of[t, 1] == -1 and group_of[t, 2] == -1:
                    orient[t] = group_orient[g]
                if orient[t] != group_orient[g]:
                    continue
                group_of[t, k] = g
                visit_face[n_visit] = t
                n_visit += 1
                right = nb[t, (k + 2) % 3]
                left = nb[t, k]
                if right >= 0:
                    stack[top] = right
                    top += 1
                if left >= 0:
                    stack[top] = left
                    top += 1
    group_start[n_groups] = n_visit
    return n_groups


@numba.njit(cache=True, nogil=True)
def corner_frames(faces, p, nrm, vos, vot, usable, area2, use_angle, ps_out, pt_out, w_out):
    """Per corner of the good triangles (G, 3), in order: dP/du and dP/dv made perpendicular to the corner's
    normal and normalised (ps_out, pt_out (3G, 3); zero stays zero), and its weight w_out (3G,): the corner
    angle in the tangent plane (use_angle) or half the triangle's 3D area; 0 for an unusable triangle."""
    for f in range(faces.shape[0]):
        for k in range(3):
            c = 3 * f + k
            v = faces[f, k]
            x, y, z, _ = project(nrm, v, vos[f, 0], vos[f, 1], vos[f, 2])
            ps_out[c, 0] = x
            ps_out[c, 1] = y
            ps_out[c, 2] = z
            x, y, z, _ = project(nrm, v, vot[f, 0], vot[f, 1], vot[f, 2])
            pt_out[c, 0] = x
            pt_out[c, 1] = y
            pt_out[c, 2] = z
            w = 0.0
            if usable[f]:
                if use_angle:
                    w = corner_angle(p, nrm, v, faces[f, (k + 2) % 3], faces[f, (k + 1) % 3])
                else:
                    w = 0.5 * area2[f]
                if not math.isfinite(w):
                    w = 0.0
            w_out[c] = w


@numba.njit(cache=True, nogil=True)
def group_sums(group_of, usable_corner, ps, pt, w, n_groups, acc, total, s_os, s_ot, len_os, len_ot):
    """Per group, in corner order: acc = sum w * ps, total = sum w, and over its usable corners the plain sums
    s_os, s_ot of ps, pt and of their lengths len_os, len_ot (for :func:`needs_subgroups`)."""
    for c in range(group_of.shape[0]):
        g = group_of[c]
        if g < 0 or not usable_corner[c]:
            continue
        wc = w[c]
        for d in range(3):
            acc[g, d] += wc * ps[c, d]
            s_os[g, d] += ps[c, d]
            s_ot[g, d] += pt[c, d]
        total[g] += wc
        len_os[g] += math.sqrt(ps[c, 0] ** 2 + ps[c, 1] ** 2 + ps[c, 2] ** 2)
        len_ot[g] += math.sqrt(pt[c, 0] ** 2 + pt[c, 1] ** 2 + pt[c, 2] ** 2)


@numba.njit(cache=True, nogil=True)
def subgroups(wf, usable, ps, pt, w, thres_cos, g, v, members, ts_out, ts_len, n_ts, corner_ts):
    """MikkTSpace's sub-groups of group g (vertex v; its triangles ``members`` in visiting order): triangle f's
    set is every member t that is unusable, or whose dP/du and dP/dv have cos > thres_cos with f's; equal
    sets share one tangent (angle-weighted sum of the set's usable corners). Writes ts_out/ts_len from n_ts
    and corner_ts (G, 3); returns the new n_ts."""
    m = members.shape[0]
    corner = np.empty(m, np.int64)
    for q in range(m):
        f = members[q]
        corner[q] = 3 * f + _corner_at(wf, f, v)
    member = np.empty((m, m), np.bool_)
    for q in range(m):
        cq = corner[q]
        for r in range(m):
            cr = corner[r]
            cs = ps[cq, 0] * ps[cr, 0] + ps[cq, 1] * ps[cr, 1] + ps[cq, 2] * ps[cr, 2]
            ct = pt[cq, 0] * pt[cr, 0] + pt[cq, 1] * pt[cr, 1] + pt[cq, 2] * pt[cr, 2]
            member[q, r] = (not usable[members[q]]) or (not usable[members[r]]) or q == r or (
                cs > thres_cos and ct > thres_cos)
    sub_of = np.empty(m, np.int64)
    for q in range(m):
        found = -1
        for r in range(q):
            if rows_equal(member, q, r):
                found = sub_of[r]
                break
        if found < 0:
            found = n_ts
            n_ts += 1
            sx = 0.0
            sy = 0.0
            sz = 0.0
            total = 0.0
            for s in range(m):
                if member[q, s] and usable[members[s]]:
                    c = corner[s]
                    sx += w[c] * ps[c, 0]
                    sy += w[c] * ps[c, 1]
                    sz += w[c] * ps[c, 2]
                    total += w[c]
            length = math.sqrt(sx * sx + sy * sy + sz * sz)
            if length > 0.0:
                sx /= length
                sy /= length
                sz /= length
            ts_out[found, 0] = sx
            ts_out[found, 1] = sy
            ts_out[found, 2] = sz
            ts_len[found] = length / total if total > 0.0 else 0.0
        sub_of[q] = found
        corner_ts[corner[q] // 3, corner[q] % 3] = found
    return n_ts


@numba.njit(cache=True, nogil=True)
def degenerate_corners(rep, good_corner_v, good_corner_ts, degen_v, degen_ts):
    """MikkTSpace's DegenEpilogue: a corner of a dropped triangle takes the tangent space of the first corner
    of a good triangle at the same welded vertex (-1, the default frame, if there is none).

    rep (N,) welded vertex; good_corner_v / good_corner_ts (3G,) welded vertex and id of the good corners
    in order; degen_v (D,) welded vertex of each dropped corner; degen_ts (D,) out.
    """
    first = np.full(rep.shape[0], -2, np.int64)
    for c in range(good_corner_v.shape[0]):
        v = good_corner_v[c]
        if first[v] == -2:
            first[v] = good_corner_ts[c]
    for c in range(degen_v.shape[0]):
        x = first[degen_v[c]]
        degen_ts[c] = -1 if x == -2 else x


@numba.njit(cache=True, nogil=True)
def output_vertices(corner_v, corner_id, n_vert, corner_new, out_source, out_id):
    """One output vertex per (input vertex, tangent-space id) met in corner order: corner_new (3F,) the output
    vertex of each corner; out_source / out_id (capacity N + 3F) filled in input-vertex order, a vertex's
    ids in the order its corners first name them; a vertex no corner uses keeps one output vertex with
    id -2. Returns the number of output vertices."""
    nc = corner_v.shape[0]
    first = np.full(n_vert, -3, np.int64)
    head = np.full(n_vert, -1, np.int64)
    nxt = np.empty(nc, np.int64)
    e_id = np.empty(nc, np.int64)
    e_slot = np.empty(nc, np.int64)
    n_extra = 0
    count = np.ones(n_vert, np.int64)
    slot = np.empty(nc, np.int64)
    for c in range(nc):
        v = corner_v[c]
        i = corner_id[c]
        if first[v] == -3:
            first[v] = i
            slot[c] = 0
        elif first[v] == i:
            slot[c] = 0
        else:
            e = head[v]
            while e >= 0 and e_id[e] != i:
                e = nxt[e]
            if e < 0:
                e = n_extra
                n_extra += 1
                e_id[e] = i
                e_slot[e] = count[v]
                count[v] += 1
                nxt[e] = head[v]
                head[v] = e
            slot[c] = e_slot[e]
    offset = np.empty(n_vert, np.int64)
    total = 0
    for v in range(n_vert):
        offset[v] = total
        out_source[total] = v
        out_id[total] = first[v] if first[v] != -3 else -2
        for k in range(1, count[v]):
            out_source[total + k] = v
        total += count[v]
    for v in range(n_vert):
        e = head[v]
        while e >= 0:
            out_id[offset[v] + e_slot[e]] = e_id[e]
            e = nxt[e]
    for c in range(nc):
        corner_new[c] = offset[corner_v[c]] + slot[c]
    return total
