"""Neighbour search: the source report's spatial hash, built by a counting sort into flat arrays.

Kelager 2006 (sec. 4.4) / Teschner et al. 2003, as in the report (sec. 3.6.3): a particle at
``r`` lies in cell ``floor(r / h)`` (cell size = support radius h), whose hash is

    hash(i, j, k) = (i * 73856093  xor  j * 19349663  xor  k * 83492791)  mod  n_H,

``n_H`` the first prime larger than ``2 n``. Instead of the report's dictionary of lists, the
table is two flat arrays built in O(n) by a counting sort: ``cell_start`` (n_H + 1 offsets) and
``order`` (particle indices sorted by hash). The simulation then reorders the particle arrays
into that order, so a bucket's particles are contiguous in memory (measured in
``benchmarks/core.py``). A query visits the buckets of the 27 cells around a particle, each
bucket once even when two cells collide in the table, and keeps the particles within ``h``.

The neighbour list has a fixed capacity per particle (``nbr`` of shape (N, K), ``cnt`` (N,));
a particle with more neighbours sets ``overflow[0]`` and the caller raises in Python (jax-md
style: never raise inside njit code). Each list includes the particle itself (density with
self, report sec. 3.1). ``brute_force_neighbors`` is the O(n^2) reference of the tests.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

P1 = 73856093
P2 = 19349663
P3 = 83492791
CHUNK = 256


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


@njit(parallel=True, cache=True)
def gather_rows(src, order, dst):
    for i in prange(order.shape[0]):
        for d in range(src.shape[1]):
            dst[i, d] = src[order[i], d]


@njit(parallel=True, cache=True)
def gather(src, order, dst):
    for i in prange(order.shape[0]):
        dst[i] = src[order[i]]


@njit(parallel=True, cache=True, fastmath=True)
def build_neighbor_list(x, h, n_h, cell_start, order, nbr, cnt, overflow):
    """Neighbours within h of every particle (self included), from the sorted hash table.

    Bucket ``b`` holds particles ``order[cell_start[b]:cell_start[b+1]]`` (the identity once the
    arrays were reordered into table order). Works in chunks so each chunk owns a scratch
    list of the 27 bucket ids, reused while consecutive particles share a cell.
    """
    n = x.shape[0]
    cap = nbr.shape[1]
    h2 = h * h
    inv_h = 1.0 / h
    n_chunks = (n + CHUNK - 1) // CHUNK
    for c in prange(n_chunks):
        buckets = np.empty(27, np.int64)
        nb = 0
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
                for dz in range(-1, 2):
                    for dy in range(-1, 2):
                        for dx in range(-1, 2):
                            b = cell_hash(cx + dx, cy + dy, cz + dz, n_h)
                            dup = False
                            for q in range(nb):
                                if buckets[q] == b:
                                    dup = True
                                    break
                            if not dup:
                                buckets[nb] = b
                                nb += 1
            k = 0
            for q in range(nb):
                b = buckets[q]
                for q in range(cell_start[b], cell_start[b + 1]):
                    j = order[q]
                    rx = xi - x[j, 0]
                    ry = yi - x[j, 1]
                    rz = zi - x[j, 2]
                    if rx * rx + ry * ry + rz * rz < h2:
                        if k < cap:
                            nbr[i, k] = j
                        k += 1
            if k > cap:
                overflow[0] = max(overflow[0], k)
                k = cap
            cnt[i] = k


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


class NeighborOverflow(RuntimeError):
    pass


class HashGrid:
    """The spatial hash and neighbour list with their buffers (reused from step to step)."""

    def __init__(self, n: int, h: float, capacity: int):
        self.h = float(h)
        self.capacity = int(capacity)
        self.resize(n)

    def resize(self, n: int):
        self.n = n
        self.n_h = next_prime(2 * max(n, 1))
        self.keys = np.empty(n, np.int64)
        self.cell_start = np.zeros(self.n_h + 1, np.int64)
        self.order = np.empty(n, np.int64)
        self.identity = np.arange(n, dtype=np.int64)
        self.nbr = np.empty((n, self.capacity), np.int32)
        self.cnt = np.zeros(n, np.int32)
        self.overflow = np.zeros(1, np.int64)

    def sort(self, x):
        """Hash every particle and counting-sort; returns ``order`` (x[order] is table order)."""
        if x.shape[0] != self.n:
            self.resize(x.shape[0])
        compute_keys(x, 1.0 / self.h, self.n_h, self.keys)
        counting_sort(self.keys, self.cell_start, self.order)
        return self.order

    def build(self, x, reordered: bool):
        """Neighbour lists; ``reordered``: x was permuted into table order after ``sort``."""
        self.overflow[0] = 0
        order = self.identity if reordered else self.order
        build_neighbor_list(x, self.h, self.n_h, self.cell_start, order, self.nbr, self.cnt,
                            self.overflow)
        if self.overflow[0] > 0:
            raise NeighborOverflow(
                f"a particle has {int(self.overflow[0])} neighbours, more than the capacity "
                f"fluid.max_neighbors = {self.capacity}: the fluid is over-compressed "
                f"(raise max_neighbors or lower the time step)")

    @property
    def pairs(self) -> int:
        return int(self.cnt.sum())
