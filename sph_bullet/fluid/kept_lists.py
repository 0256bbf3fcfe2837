"""Kept neighbour lists (a Verlet skin): lists built within ``h (1 + skin)`` are kept over
several steps while no particle moved more than half the skin (``max_moved2``), and each
step's lists are the kept pairs within ``h`` now (``refine_lists``, ``refine_half_lists``)."""
from __future__ import annotations

from numba import njit, prange

from .periodic import OPEN, nearest


@njit(parallel=True, cache=True, fastmath=True)
def max_moved2(x, x_ref, per=OPEN):
    """The largest squared displacement ``|x_i - x_ref_i|^2`` (the Verlet skin's test; a
    prange max reduction, as ``integrate.max_norms``), the nearest image's in a periodic
    domain (``per``: a particle wrapped through a face has moved its step, not the period)."""
    best = 0.0
    for i in prange(x.shape[0]):
        dx, dy, dz = nearest(x[i, 0] - x_ref[i, 0], x[i, 1] - x_ref[i, 1],
                             x[i, 2] - x_ref[i, 2], per)
        best = max(best, dx * dx + dy * dy + dz * dz)
    return best


@njit(cache=True, fastmath=True, inline="always")
def _within(x, xi, j, cut2, per=OPEN):
    rx, ry, rz = nearest(xi[0] - x[j, 0], xi[1] - x[j, 1], xi[2] - x[j, 2], per)
    return rx * rx + ry * ry + rz * rz < cut2


@njit(parallel=True, cache=True, fastmath=True)
def refine_half_lists(x, cut, rows, knbr, kcnt, kone, nbr, cnt, one, incoming, deg):
    """The pairs of the kept half lists (``knbr``, ``kcnt``, ``kone``: built with a skin) that
    lie within ``cut`` of each other now, into ``nbr``, ``cnt``, ``one`` (the same runs
    ``rows``, scattered entries first, then one-sided ones); ``deg`` the full counts, self
    included (``incoming``: zeros, left zero). A pass over the lists, not over the cells: the
    per-step half of kept lists (``FluidSolver.neighbors``), so every pair pass sees the pairs
    within h only."""
    cut2 = cut * cut
    for g in prange(rows.shape[0] - 1):
        for i in range(rows[g], rows[g + 1]):
            xi = (x[i, 0], x[i, 1], x[i, 2])
            own = kcnt[i]
            k = 0
            for q in range(own):
                j = knbr[i, q]
                keep = _within(x, xi, j, cut2)
                nbr[i, k] = j
                k += keep
                incoming[j] += keep  # j is in this run
            cnt[i] = k
            for q in range(own, own + kone[i]):
                j = knbr[i, q]
                nbr[i, k] = j
                k += _within(x, xi, j, cut2)
            one[i] = k - cnt[i]
        for i in range(rows[g], rows[g + 1]):
            deg[i] = 1 + cnt[i] + one[i] + incoming[i]
            incoming[i] = 0


@njit(parallel=True, cache=True, fastmath=True)
def refine_lists(x, cut, knbr, kcnt, per, nbr, cnt):
    """``refine_half_lists`` for full lists (self included: r = 0), pairs at their nearest
    image in a periodic domain (``per``: ``periodic``)."""
    cut2 = cut * cut
    for i in prange(x.shape[0]):
        xi = (x[i, 0], x[i, 1], x[i, 2])
        k = 0
        for q in range(kcnt[i]):
            j = knbr[i, q]
            nbr[i, k] = j
            k += _within(x, xi, j, cut2, per)
        cnt[i] = k
