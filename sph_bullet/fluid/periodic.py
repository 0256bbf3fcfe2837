"""Periodic domains: particles leaving one face of the domain enter at the opposite one, and
neighbours see across it (``[domain] periodic = [bool, bool, bool]``).

A periodic axis d of the domain [lo_d, hi_d) has the period L_d = hi_d - lo_d. Positions are
kept in [lo_d, hi_d) (``wrap``, after every step) and every pair vector is taken as its
nearest image (the minimum image convention, Allen & Tildesley 1987, sec. 1.5.2):

    r_ij = x_i - x_j - L_d rint((x_i - x_j)_d / L_d)   on each periodic axis d,

which is the pair within h across the face as long as L_d >= 3 h (checked where the period is
made: ``period``). The pair passes take the period as ``per = (L_x, L_y, L_z, 1/L_x, 1/L_y,
1/L_z)``, zeros on open axes, where the formula gives r_ij unchanged; the half-list passes
(open domains only) leave ``per`` at its default ``OPEN``, a compile-time constant, so their
code is the open one.

The neighbour lists of a periodic domain are full lists from a hash of cells that tile each
periodic axis exactly (``m_d = floor(L_d / h)`` cells of size L_d / m_d >= h): the 27 cells
around a particle wrap across the faces, and a wrapped cell's candidates are shifted by
+-L_d, so the distance test and the lists are those of the open build
(``build_periodic_lists``; the tests check them against the minimum-image brute force).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .hashing import add_once, candidate_buffers, cell_hash, store_neighbors
from .simd import select


OPEN = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # ``per`` of an open domain


def period(lo, hi, periodic, h: float):
    """``per`` (module doc) for the domain [lo, hi) periodic on the axes ``periodic`` (3
    bools); raises ValueError naming the axis whose period is under 3 h or not finite (the
    scene reader reports it as ``domain.periodic``)."""
    per = [0.0] * 6
    for d in range(3):
        if not periodic[d]:
            continue
        L = float(hi[d]) - float(lo[d])
        if not (math.isfinite(L) and L >= 3.0 * h):
            raise ValueError(f"the periodic axis {'xyz'[d]} spans {L:g} m, under 3 support "
                             f"radii ({3.0 * h:g} m) or not finite: widen the domain")
        per[d] = L
        per[3 + d] = 1.0 / L
    return tuple(per)


@njit(cache=True, fastmath=True, inline="always")
def nearest(rx, ry, rz, per):
    """The nearest image of the pair vector (rx, ry, rz) (module doc); itself on open axes."""
    return (rx - per[0] * np.rint(rx * per[3]), ry - per[1] * np.rint(ry * per[4]),
            rz - per[2] * np.rint(rz * per[5]))


@njit(parallel=True, cache=True)
def wrap(x, lo, per):
    """Positions on periodic axes back into [lo_d, lo_d + L_d); the others as they are."""
    for i in prange(x.shape[0]):
        for d in range(3):
            L = per[d]
            if L > 0.0:
                q = x[i, d] - lo[d]
                if q < 0.0 or q >= L:
                    q -= L * math.floor(q * per[3 + d])
                    x[i, d] = lo[d] + min(max(q, 0.0), L * (1.0 - 1e-15))


@njit(cache=True, inline="always")
def _axis_cell(q, d, lo, per, m, inv_h):
    """Cell index along axis d of coordinate q: of m[d] cells tiling [lo_d, lo_d + L_d) on a
    periodic axis, of size h on an open one."""
    if m[d] > 0:
        c = np.int64(math.floor((q - lo[d]) * per[3 + d] * m[d]))
        return min(max(c, 0), m[d] - 1)
    return np.int64(math.floor(q * inv_h))


@njit(parallel=True, cache=True)
def periodic_keys(x, inv_h, lo, per, m, n_h, keys):
    """Hash key of each particle's cell (``_axis_cell``)."""
    for i in prange(x.shape[0]):
        keys[i] = cell_hash(_axis_cell(x[i, 0], 0, lo, per, m, inv_h),
                            _axis_cell(x[i, 1], 1, lo, per, m, inv_h),
                            _axis_cell(x[i, 2], 2, lo, per, m, inv_h), n_h)


@njit(cache=True, inline="always")
def _step(c, dc, d, per, m):
    """(neighbour cell index, shift of its candidates) along axis d, wrapped on a periodic
    axis: a cell past the last is the first, its particles seen at +L_d (and the reverse)."""
    q = c + dc
    if m[d] > 0:
        if q < 0:
            return q + m[d], -1
        if q >= m[d]:
            return q - m[d], 1
    return q, 0


CHUNK = 256


@njit(parallel=True, cache=True, fastmath=True)
def build_periodic_lists(x, h, n_h, cell_start, order, lo, per, m, nbr, cnt, overflow):
    """Full neighbour lists (self included) of a periodic domain from the hash of
    ``periodic_keys`` (``order``/``cell_start`` its counting sort): each of the 27 cells
    around a particle's, wrapped (``_step``), is visited once per shift, its candidates at
    their image's position, so ``simd.select`` keeps those within h of the nearest image.
    Chunks of consecutive particles share the candidates while they share a cell."""
    n = x.shape[0]
    h2 = h * h
    inv_h = 1.0 / h
    n_chunks = (n + CHUNK - 1) // CHUNK
    for c in prange(n_chunks):
        visit = np.empty(27, np.int64)  # bucket * 27 + shift code: each bucket once per shift
        size = 512
        cid, cxs, cys, czs, r2s, sel = candidate_buffers(size)
        nc = 0
        pc = (np.int64(-1), np.int64(-1), np.int64(-(2**62)))
        for i in range(c * CHUNK, min(n, (c + 1) * CHUNK)):
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            cell = (_axis_cell(xi, 0, lo, per, m, inv_h), _axis_cell(yi, 1, lo, per, m, inv_h),
                    _axis_cell(zi, 2, lo, per, m, inv_h))
            if cell != pc:
                pc = cell
                nv = 0
                total = 0
                for dz in range(-1, 2):
                    qz, sz = _step(cell[2], dz, 2, per, m)
                    for dy in range(-1, 2):
                        qy, sy = _step(cell[1], dy, 1, per, m)
                        for dx in range(-1, 2):
                            qx, sx = _step(cell[0], dx, 0, per, m)
                            b = cell_hash(qx, qy, qz, n_h)
                            key = b * 27 + (sx + 1) + 3 * (sy + 1) + 9 * (sz + 1)
                            nv, added = add_once(visit, nv, key)
                            if added:
                                total += cell_start[b + 1] - cell_start[b]
                if total > size:
                    size = 2 * total
                    cid, cxs, cys, czs, r2s, sel = candidate_buffers(size)
                nc = 0
                for q in range(nv):
                    b = visit[q] // 27
                    code = visit[q] % 27
                    ox = (code % 3 - 1) * per[0]
                    oy = ((code // 3) % 3 - 1) * per[1]
                    oz = (code // 9 - 1) * per[2]
                    for p in range(cell_start[b], cell_start[b + 1]):
                        j = order[p]
                        cid[nc] = j
                        cxs[nc] = x[j, 0] + ox
                        cys[nc] = x[j, 1] + oy
                        czs[nc] = x[j, 2] + oz
                        nc += 1
            k = select(xi, yi, zi, cid, cxs, cys, czs, 0, nc, h2, r2s, sel)
            store_neighbors(i, sel, k, nbr, cnt, overflow)


@njit(cache=True)
def brute_force_periodic(x, h, per, nbr, cnt):
    """O(n^2) reference: every j whose nearest image lies within h of x_i, self included, in
    index order."""
    n = x.shape[0]
    h2 = h * h
    for i in range(n):
        k = 0
        for j in range(n):
            rx, ry, rz = nearest(x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2], per)
            if rx * rx + ry * ry + rz * rz < h2:
                if k < nbr.shape[1]:
                    nbr[i, k] = j
                k += 1
        cnt[i] = min(k, nbr.shape[1])
