"""The source report's spatial hash, built by a counting sort into flat arrays, and the full
neighbour lists from it (``fluid.neighbors`` gives the overview).

Kelager 2006 (sec. 4.4) / Teschner et al. 2003 (report sec. 3.6.3): a particle at ``r`` lies in
cell ``floor(r / h)``, hashed ``(i P1 xor j P2 xor k P3) mod n_H`` with ``n_H`` the first prime
above ``2 n``; ``cell_start`` (n_H + 1 offsets) and ``order`` (particle indices by hash) are the
table. ``brute_force_neighbors`` is the O(n^2) reference of the tests.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .simd import LANES, select


P1 = 73856093
P2 = 19349663
P3 = 83492791
CHUNK = 256


# INDEX: the dtype of the lists' entries (``nbr``, ``hnbr``, the build's candidates). Unsigned,
# so that Numba indexes the particle arrays with them directly: a signed index gets the
# negative-index wraparound (a shift, a mask and an add per array read) in every pair of every
# pass. Measured on the peer dam break's state at t = 0.35 s (125k particles, 2 threads, one
# process, best of 41): a DFSPH stiffness pass 4.32 -> 3.72-3.86 ms, an apply pass 4.0 -> 3.36.
INDEX = np.uint32


def is_prime(c: int) -> bool:
    if c < 2:
        return False
    if c % 2 == 0:
        return c == 2
    return all(c % d for d in range(3, math.isqrt(c) + 1, 2))


def next_prime(n: int) -> int:
    """The first prime strictly greater than n."""
    c = n + 1
    while not is_prime(c):
        c += 1
    return c


@njit(cache=True, inline="always")
def cell_hash(cx, cy, cz, n_h):
    v = (cx * P1) ^ (cy * P2) ^ (cz * P3)
    r = v % n_h
    if r < 0:
        r += n_h
    return r


@njit(parallel=True, cache=True, fastmath=True)
def compute_keys(x, inv_h, n_h, keys):
    for i in prange(x.shape[0]):
        cx = np.int64(math.floor(x[i, 0] * inv_h))
        cy = np.int64(math.floor(x[i, 1] * inv_h))
        cz = np.int64(math.floor(x[i, 2] * inv_h))
        keys[i] = cell_hash(cx, cy, cz, n_h)


@njit(cache=True)
def counting_sort(keys, cell_start, order):
    """Stable counting sort of particle indices by hash key, O(n + n_H), no allocation.

    Afterwards bucket b holds ``order[cell_start[b]:cell_start[b + 1]]``.
    """
    n_h = cell_start.shape[0] - 1
    n = keys.shape[0]
    cell_start[:] = 0
    for i in range(n):
        cell_start[keys[i]] += 1
    for b in range(1, n_h):
        cell_start[b] += cell_start[b - 1]
    cell_start[n_h] = n
    for i in range(n - 1, -1, -1):
        k = keys[i]
        cell_start[k] -= 1
        order[cell_start[k]] = i


@njit(cache=True, inline="always")
def add_once(keys, nk, key):
    """Append ``key`` to ``keys[:nk]`` unless it is there already (a bucket reached from two
    cells whose hashes collide is gathered once); returns (the new count, whether added)."""
    for q in range(nk):
        if keys[q] == key:
            return nk, False
    keys[nk] = key
    return nk + 1, True


@njit(cache=True, inline="always")
def candidate_buffers(size):
    """Candidate buffers of ``build_neighbor_list``: ids, x, y, z, r^2 and the selection, with
    the slack ``simd.select`` reads and writes past the candidates."""
    n = size + LANES - 1
    return (np.empty(n, INDEX), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n, INDEX))


@njit(cache=True, inline="always")
def store_neighbors(i, sel, k, nbr, cnt, overflow):
    """Particle ``i``'s ``k`` selected neighbours into its row, at most the capacity; the
    largest count asked for goes to ``overflow[0]`` (checked in Python, never raised here)."""
    cap = nbr.shape[1]
    for q in range(min(k, cap)):
        nbr[i, q] = sel[q]
    if k > cap:
        overflow[0] = max(overflow[0], k)
        k = cap
    cnt[i] = k


@njit(parallel=True, cache=True, fastmath=True)
def build_neighbor_list(x, h, n_h, cell_start, order, nbr, cnt, overflow):
    """Neighbours within h of every particle (self included), from the hash table.

    Bucket ``b`` holds particles ``order[cell_start[b]:cell_start[b+1]]``. Works in chunks of
    consecutive particles; while consecutive particles share a cell (the arrays are kept in
    cell order, see ``spatial_keys``), the candidates of that cell's 27 buckets are gathered
    once into contiguous scratch arrays, so the distance test per particle is a vectorisable
    loop (``simd.select``).
    """
    n = x.shape[0]
    h2 = h * h
    inv_h = 1.0 / h
    n_chunks = (n + CHUNK - 1) // CHUNK
    for c in prange(n_chunks):
        buckets = np.empty(27, np.int64)
        size = 512
        cid, cxs, cys, czs, r2s, sel = candidate_buffers(size)
        nc = 0
        pcx = np.int64(-(2**62))
        pcy = np.int64(0)
        pcz = np.int64(0)
        i_end = min(n, (c + 1) * CHUNK)
        for i in range(c * CHUNK, i_end):
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            cx = np.int64(math.floor(xi * inv_h))
            cy = np.int64(math.floor(yi * inv_h))
            cz = np.int64(math.floor(zi * inv_h))
            if cx != pcx or cy != pcy or cz != pcz:
                pcx, pcy, pcz = cx, cy, cz
                nb = 0
                total = 0
                for dz in range(-1, 2):
                    for dy in range(-1, 2):
                        for dx in range(-1, 2):
                            b = cell_hash(cx + dx, cy + dy, cz + dz, n_h)
                            nb, added = add_once(buckets, nb, b)
                            if added:
                                total += cell_start[b + 1] - cell_start[b]
                if total > size:
                    size = 2 * total
                    cid, cxs, cys, czs, r2s, sel = candidate_buffers(size)
                nc = 0
                for q in range(nb):
                    b = buckets[q]
                    for p in range(cell_start[b], cell_start[b + 1]):
                        j = order[p]
                        cid[nc] = j
                        cxs[nc] = x[j, 0]
                        cys[nc] = x[j, 1]
                        czs[nc] = x[j, 2]
                        nc += 1
            k = select(xi, yi, zi, cid, cxs, cys, czs, 0, nc, h2, r2s, sel)
            store_neighbors(i, sel, k, nbr, cnt, overflow)


@njit(cache=True)
def brute_force_neighbors(x, h, nbr, cnt):
    """O(n^2) reference: every j with |x_i - x_j| < h, self included, in index order."""
    n = x.shape[0]
    h2 = h * h
    for i in range(n):
        k = 0
        for j in range(n):
            r2 = 0.0
            for d in range(3):
                dd = x[i, d] - x[j, d]
                r2 += dd * dd
            if r2 < h2:
                if k < nbr.shape[1]:
                    nbr[i, k] = j
                k += 1
        cnt[i] = min(k, nbr.shape[1])
