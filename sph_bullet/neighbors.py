"""Neighbour search: the source report's spatial hash, built by a counting sort into flat arrays.

Kelager 2006 (sec. 4.4) / Teschner et al. 2003, as in the report (sec. 3.6.3): a particle at
``r`` lies in cell ``floor(r / h)`` (cell size = support radius h), whose hash is

    hash(i, j, k) = (i * 73856093  xor  j * 19349663  xor  k * 83492791)  mod  n_H,

``n_H`` the first prime larger than ``2 n``. Instead of the report's dictionary of lists, the
table is two flat arrays built in O(n) by a counting sort: ``cell_start`` (n_H + 1 offsets) and
``order`` (particle indices sorted by hash). Separately, the simulation reorders the particle
arrays into cell order every step (``spatial_keys``, another counting sort), so neighbours
are close in memory (measured in ``benchmarks/core.py``; the hash order itself scatters
neighbouring cells and was slower than no reordering at all). A query visits the buckets of the 27 cells around a particle, each
bucket once even when two cells collide in the table, and keeps the particles within ``h``.

The neighbour list has a fixed capacity per particle (``nbr`` of shape (N, K), ``cnt`` (N,));
a particle with more neighbours sets ``overflow[0]`` and the caller raises in Python (jax-md
style: never raise inside njit code). Each list includes the particle itself (density with
self, report sec. 3.1). ``brute_force_neighbors`` is the O(n^2) reference of the tests.

Half lists (``build_half_list_dense``, the default of the wcsph and dfsph solvers without
surface tension): each pair within h once, self left out, so a pair pass evaluates a pair once
for both particles. Numba's CPU ``prange`` has no atomic add, so the particles are dealt out in
one contiguous run per thread (``run_bounds``) and a pass adds j's share of a pair only where j
is in its own run; a pair across two runs is listed in both rows as a one-sided entry (i's
share only), as in the full lists (``add_one_sided``). Each run finishes its own particles in
the same thread, with one accumulator array (n, components) for all (``HashGrid.scatter``).
The sums are the full lists' to round-off, in an order that depends on the thread count.
``HashGrid.deg`` keeps each particle's full count (the time step's free particles, the
capacity check).
"""
from __future__ import annotations

import math

import numba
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


@njit(parallel=True, cache=True)
def gather_rows(src, order, dst):
    for i in prange(order.shape[0]):
        for d in range(src.shape[1]):
            dst[i, d] = src[order[i], d]


@njit(parallel=True, cache=True)
def gather(src, order, dst):
    for i in prange(order.shape[0]):
        dst[i] = src[order[i]]


@njit(parallel=True, cache=True)
def permute_rows(arr, order, scratch):
    """``arr[:] = arr[order]`` for an (n, k) array, through ``scratch`` (n, k): the gather
    and the copy back both parallel (the copy back in NumPy, one thread, took longer than
    the gather: 0.20 against 0.16 ms for (125k, 3))."""
    for i in prange(order.shape[0]):
        for d in range(arr.shape[1]):
            scratch[i, d] = arr[order[i], d]
    for i in prange(order.shape[0]):
        for d in range(arr.shape[1]):
            arr[i, d] = scratch[i, d]


@njit(parallel=True, cache=True)
def permute(arr, order, scratch):
    """``arr[:] = arr[order]`` for an (n,) array, through ``scratch`` (``permute_rows``)."""
    for i in prange(order.shape[0]):
        scratch[i] = arr[order[i]]
    for i in prange(order.shape[0]):
        arr[i] = scratch[i]


@njit(cache=True, inline="always")
def _scratch(size):
    """Candidate buffers of ``build_neighbor_list``: ids, x, y, z, r^2 and the selection, with
    the slack ``simd.select`` reads and writes past the candidates."""
    n = size + LANES - 1
    return (np.empty(n, INDEX), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n, INDEX))


@njit(cache=True, inline="always")
def _store(i, sel, k, nbr, cnt, overflow):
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
        cid, cxs, cys, czs, r2s, sel = _scratch(size)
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
                            dup = False
                            for q in range(nb):
                                if buckets[q] == b:
                                    dup = True
                                    break
                            if not dup:
                                buckets[nb] = b
                                nb += 1
                                total += cell_start[b + 1] - cell_start[b]
                if total > size:
                    size = 2 * total
                    cid, cxs, cys, czs, r2s, sel = _scratch(size)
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
            _store(i, sel, k, nbr, cnt, overflow)


TILE = 8


@njit(cache=True, inline="always")
def _row(y, z, nty):
    """Index of the row of cells (y, z) (a row runs along x) in the tiled order: the (y, z)
    plane in tiles of TILE x TILE rows, row-major inside a tile. A cell's 9 neighbour rows
    then lie within a few tiles' rows of it instead of a whole z plane away: at 1M particles
    a plane of cells is 3.8 MB of positions and velocities, a tile row 0.3 MB (fits in L2)."""
    return (((z // TILE) * nty + y // TILE) * TILE + z % TILE) * TILE + y % TILE


@njit(cache=True, inline="always")
def _row_yz(r, nty):
    """(y, z) of row ``r``: the inverse of ``_row``."""
    t = r // (TILE * TILE)
    return (t % nty) * TILE + r % TILE, (t // nty) * TILE + (r // TILE) % TILE


@njit(parallel=True, cache=True)
def particle_bounds(x, out):
    """The particles' bounding box: ``out[0:3]`` the least and ``out[3:6]`` the largest
    coordinates (one parallel pass)."""
    x0 = x[0, 0]
    x1 = x[0, 0]
    y0 = x[0, 1]
    y1 = x[0, 1]
    z0 = x[0, 2]
    z1 = x[0, 2]
    for i in prange(x.shape[0]):
        x0 = min(x0, x[i, 0])
        x1 = max(x1, x[i, 0])
        y0 = min(y0, x[i, 1])
        y1 = max(y1, x[i, 1])
        z0 = min(z0, x[i, 2])
        z1 = max(z1, x[i, 2])
    out[0] = x0
    out[1] = y0
    out[2] = z0
    out[3] = x1
    out[4] = y1
    out[5] = z1


@njit(parallel=True, cache=True, fastmath=True)
def spatial_keys(x, inv_h, keys, box):
    """Linear index of each particle's cell in the particles' bounding box of cells, x fastest
    along rows of cells and the rows in tiles (``_row``); returns the number of cells (tiles
    padded). Sorting by it (a counting sort, O(n)) keeps particles of one cell together,
    a row's cells contiguous, and neighbouring rows close in memory."""
    n = x.shape[0]
    if n == 0:
        return 1
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    bb = np.empty(6)
    particle_bounds(x, bb)  # one parallel pass (serial per axis: 0.42 ms at 125k)
    for d in range(3):
        lo[d] = np.int64(math.floor(bb[d] * inv_h))
        hi[d] = np.int64(math.floor(bb[3 + d] * inv_h))
    nx = hi[0] - lo[0] + 1
    ny = hi[1] - lo[1] + 1
    nz = hi[2] - lo[2] + 1
    box[0] = lo[0]
    box[1] = lo[1]
    box[2] = lo[2]
    box[3] = nx
    box[4] = ny
    box[5] = nz
    nty = (ny + TILE - 1) // TILE
    cells = nx * nty * ((nz + TILE - 1) // TILE) * TILE * TILE
    if cells > 8 * n + 4096:
        return -1  # too sparse for a counting sort: the caller keeps the hash order
    for i in prange(n):
        cx = np.int64(math.floor(x[i, 0] * inv_h)) - lo[0]
        cy = np.int64(math.floor(x[i, 1] * inv_h)) - lo[1]
        cz = np.int64(math.floor(x[i, 2] * inv_h)) - lo[2]
        keys[i] = _row(cy, cz, nty) * nx + cx
    return cells


PARTICLE_CHUNK = 256


@njit(cache=True)
def balanced_cell_chunks(cell_start, per_chunk, bounds):
    """Runs of cells holding about ``per_chunk`` particles each (at least that many, a last
    run aside), for the dense build's ``prange``: run ``c`` is cells
    ``bounds[c]:bounds[c + 1]``; returns the number of runs. ``bounds`` needs room for
    ``n / per_chunk + 2`` entries.

    Numba hands a ``prange`` to the threads in equal shares of iterations. Runs of equal cell
    counts gave one thread almost all the particles once the water filled one corner of the
    box, which is most scenes: at the peer dam break's t = 0.35 s, 124,023 of 125,000
    particles, so the build ran as fast on 1 thread as on 2 (41 ms both)."""
    n_cells = cell_start.shape[0] - 1
    m = 0
    bounds[0] = 0
    for L in range(1, n_cells):
        if cell_start[L] - cell_start[bounds[m]] >= per_chunk:
            m += 1
            bounds[m] = L
    m += 1
    bounds[m] = n_cells
    return m


@njit(parallel=True, cache=True, fastmath=True)
def build_neighbor_list_dense(x, h, box, cell_start, bounds, nbr, cnt, overflow):
    """Neighbour lists of particles stored in dense cell order (``spatial_keys``).

    Cell ``L = _row(cy, cz) nx + cx`` holds particles ``cell_start[L]:cell_start[L+1]``, so
    the three cells ``dx = -1, 0, 1`` of a row are one contiguous range: 9 ranges, no hashing.
    Works cell by cell: the candidates of a cell's 27 neighbour cells are gathered once into
    contiguous coordinate arrays shared by all its particles, so each particle's distance test
    is a vectorised pass followed by a branch-free compaction (measured at 97k particles, 2
    threads: 0.10-0.15 us per particle against 0.20 testing in place). The threads take runs
    of cells of equal particle counts (``balanced_cell_chunks``: ``bounds``). Same result as
    ``build_neighbor_list`` (the tests check both).
    """
    h2 = h * h
    nx = box[3]
    ny = box[4]
    nz = box[5]
    nty = (ny + TILE - 1) // TILE
    xf = x.reshape(-1)  # flat rows (dfsph FLAT_ROWS)
    for c in prange(bounds.shape[0] - 1):
        size = 512
        cid, cxs, cys, czs, r2s, sel = _scratch(size)
        for L in range(bounds[c], bounds[c + 1]):
            i0 = cell_start[L]
            i1 = cell_start[L + 1]
            if i1 == i0:
                continue
            cx, cy, cz, x0, x1 = _cell(L, nx, nty)
            total = 0
            for z in range(max(cz - 1, 0), min(cz + 2, nz)):
                for y in range(max(cy - 1, 0), min(cy + 2, ny)):
                    row = _row(y, z, nty) * nx
                    total += cell_start[row + x1 + 1] - cell_start[row + x0]
            if total > size:
                size = 2 * total
                cid, cxs, cys, czs, r2s, sel = _scratch(size)
            nc = 0
            for z in range(max(cz - 1, 0), min(cz + 2, nz)):
                for y in range(max(cy - 1, 0), min(cy + 2, ny)):
                    row = _row(y, z, nty) * nx
                    for j in range(cell_start[row + x0], cell_start[row + x1 + 1]):
                        cid[nc] = j
                        cxs[nc] = xf[3 * j]
                        cys[nc] = xf[3 * j + 1]
                        czs[nc] = xf[3 * j + 2]
                        nc += 1
            for i in range(i0, i1):
                k = select(xf[3 * i], xf[3 * i + 1], xf[3 * i + 2], cid, cxs, cys, czs, 0, nc, h2,
                           r2s, sel)
                _store(i, sel, k, nbr, cnt, overflow)


@njit(cache=True, inline="always")
def _cell(L, nx, nty):
    """(cx, cy, cz) of dense cell ``L`` and the x range [x0, x1] of its neighbour cells in a
    row (``_row``), for both dense builds."""
    cx = L % nx
    cy, cz = _row_yz(L // nx, nty)
    return cx, cy, cz, max(cx - 1, 0), min(cx + 1, nx - 1)


@njit(cache=True, inline="always")
def _run_cells(bounds, runs, g):
    """Cells ``[c0, c1)`` of run ``g`` of ``runs``: the cell runs ``bounds`` dealt out in
    contiguous groups (equal particle counts, as ``balanced_cell_chunks`` made them)."""
    m = bounds.shape[0] - 1
    return bounds[g * m // runs], bounds[(g + 1) * m // runs]


@njit(cache=True, inline="always")
def run_bounds(cell_start, bounds, runs, g):
    """Particles ``[lo, hi)`` of run ``g`` of ``runs`` (``_run_cells``)."""
    c0, c1 = _run_cells(bounds, runs, g)
    return cell_start[c0], cell_start[c1]


@njit(cache=True)
def run_starts(cell_start, bounds, rows):
    """``rows[g]``: the first particle of run g of ``rows.shape[0] - 1`` (``run_bounds``), and
    ``rows[-1]`` the end of the last; the passes' split of the half lists."""
    runs = rows.shape[0] - 1
    for g in range(runs):
        rows[g], rows[g + 1] = run_bounds(cell_start, bounds, runs, g)


@njit(parallel=True, cache=True, fastmath=True)
def build_half_list_dense(x, h, box, cell_start, bounds, nbr, cnt, one, incoming, foreign,
                          n_foreign, overflow):
    """Half neighbour lists: every pair within h once, self excluded (``build_neighbor_list_dense``
    lists it twice and self too), so that a pair pass computes a pair once for both particles.

    A particle of cell C lists the particles of the 13 cells ahead of C, (dz, dy, dx) > 0 in
    that order (the 9 of the row-plane above, the 3 of the row ahead in y, the next cell in x),
    and those of C after it. In dense cell order C and the next cell in x are one contiguous
    range that starts at C's first particle, so particle ``i`` of C tests that range from
    ``i + 1`` on.

    The particles are dealt out in ``foreign.shape[0]`` contiguous runs (``run_bounds``), one
    per thread; a pass writes j's share of a pair only where j is in the pass's own run, so no
    two threads write one particle. Row i holds first its ``cnt[i]`` pairs with j in i's run
    (a pass adds their terms to both), then ``one[i]`` one-sided entries (a pass adds their
    terms to i only): the pairs whose j lies in another run, listed in both rows (3% of the
    pairs with 2 runs at 125k particles). Here a run stores i's side and queues ``(j, i)`` in
    ``foreign[run]`` (``n_foreign[run]`` of them) for ``add_one_sided``, and counts into
    ``incoming[j]`` (zeros; j in its own run) how often j is listed. ``overflow[0]``: the
    longest row asked for when over the width of ``nbr``, ``overflow[1]`` the most queued
    pairs asked for when over ``foreign.shape[1]``.

    RUN_INSIDE: a cell whose candidates all lie in its run (every cell but those at the run's
    end) stores its rows as selected, without sorting the entries into the run's and the
    one-sided ones (peer dam break's state at t = 0.35 s, 125k particles, 2 threads,
    alternating in one process: 12.55 -> 11.15 ms, the same lists).
    """
    h2 = h * h
    nx = box[3]
    ny = box[4]
    nz = box[5]
    nty = (ny + TILE - 1) // TILE
    runs = foreign.shape[0]
    width = nbr.shape[1]
    room = foreign.shape[1]
    xf = x.reshape(-1)  # flat rows (dfsph FLAT_ROWS: 10.8 -> 10.3 ms at the peer)
    for gr in prange(runs):
        lo, hi = run_bounds(cell_start, bounds, runs, gr)
        nf = 0
        size = 512
        cid, cxs, cys, czs, r2s, sel = _scratch(size)
        c0, c1 = _run_cells(bounds, runs, gr)
        for L in range(c0, c1):
            i0 = cell_start[L]
            i1 = cell_start[L + 1]
            if i1 == i0:
                continue
            cx, cy, cz, x0, x1 = _cell(L, nx, nty)
            total = 0
            inside = True  # every candidate in the run (RUN_INSIDE)
            for q in range(2):  # counted, then gathered
                nc = 0
                for z in range(cz, min(cz + 2, nz)):
                    for y in range(max(cy - 1, 0), min(cy + 2, ny)):
                        if z == cz and y < cy:
                            continue
                        row = _row(y, z, nty) * nx
                        j0 = i0 if (z == cz and y == cy) else cell_start[row + x0]
                        j1 = cell_start[row + x1 + 1]
                        if q == 0:
                            total += j1 - j0
                            inside = inside and (j1 == j0 or (j0 >= lo and j1 <= hi))
                            continue
                        for j in range(j0, j1):
                            cid[nc] = j
                            cxs[nc] = xf[3 * j]
                            cys[nc] = xf[3 * j + 1]
                            czs[nc] = xf[3 * j + 2]
                            nc += 1
                if q == 0 and total > size:
                    size = 2 * total
                    cid, cxs, cys, czs, r2s, sel = _scratch(size)
            for i in range(i0, i1):
                k = select(xf[3 * i], xf[3 * i + 1], xf[3 * i + 2], cid, cxs, cys, czs,
                           i - i0 + 1, nc, h2, r2s, sel)
                if k > width:
                    overflow[0] = max(overflow[0], k)
                    k = width
                if inside:  # no one-sided entries: the row as selected
                    for q in range(k):
                        j = sel[q]
                        nbr[i, q] = j
                        incoming[j] += 1
                    cnt[i] = k
                    one[i] = 0
                    continue
                own = 0
                for q in range(k):  # the run's own pairs first, then the one-sided ones
                    j = sel[q]
                    if lo <= j < hi:
                        nbr[i, own] = j
                        own += 1
                        incoming[j] += 1
                back = k
                for q in range(k):
                    j = sel[q]
                    if j < lo or j >= hi:
                        back -= 1
                        nbr[i, back] = j
                        if nf < room:
                            foreign[gr, nf, 0] = j
                            foreign[gr, nf, 1] = i
                        nf += 1
                cnt[i] = own
                one[i] = k - own
        n_foreign[gr] = nf
        if nf > room:
            overflow[1] = max(overflow[1], nf)


@njit(parallel=True, cache=True)
def add_one_sided(cell_start, bounds, nbr, cnt, one, incoming, foreign, n_foreign, deg,
                  overflow, longest):
    """The queued pairs ``(j, i)`` of ``build_half_list_dense`` into row j as one-sided
    entries (each run takes those with j in it, from every run's queue), then ``deg[j]``:
    j's neighbours in the full sense, self included (1 + its row + how often its own run
    lists it), ``incoming`` left zero; ``longest[run]``: the run's longest row."""
    runs = foreign.shape[0]
    width = nbr.shape[1]
    for gr in prange(runs):
        lo, hi = run_bounds(cell_start, bounds, runs, gr)
        for src in range(runs):
            for q in range(min(n_foreign[src], foreign.shape[1])):
                j = foreign[src, q, 0]
                if lo <= j < hi:
                    k = cnt[j] + one[j]
                    if k < width:
                        nbr[j, k] = foreign[src, q, 1]
                        one[j] += 1
                    else:
                        overflow[0] = max(overflow[0], k + 1)
        most = 0
        for j in range(lo, hi):
            deg[j] = 1 + cnt[j] + one[j] + incoming[j]
            incoming[j] = 0
            most = max(most, cnt[j] + one[j])
        longest[gr] = most


@njit(parallel=True, cache=True, fastmath=True)
def max_moved2(x, x_ref):
    """The largest squared displacement ``|x_i - x_ref_i|^2`` (the Verlet skin's test; a
    prange max reduction, as ``integrate.max_norms``)."""
    best = 0.0
    for i in prange(x.shape[0]):
        dx = x[i, 0] - x_ref[i, 0]
        dy = x[i, 1] - x_ref[i, 1]
        dz = x[i, 2] - x_ref[i, 2]
        best = max(best, dx * dx + dy * dy + dz * dz)
    return best


@njit(cache=True, fastmath=True, inline="always")
def _within(x, xi, j, cut2):
    rx = xi[0] - x[j, 0]
    ry = xi[1] - x[j, 1]
    rz = xi[2] - x[j, 2]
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
def refine_lists(x, cut, knbr, kcnt, nbr, cnt):
    """``refine_half_lists`` for full lists (self included: r = 0)."""
    cut2 = cut * cut
    for i in prange(x.shape[0]):
        xi = (x[i, 0], x[i, 1], x[i, 2])
        k = 0
        for q in range(kcnt[i]):
            j = knbr[i, q]
            nbr[i, k] = j
            k += _within(x, xi, j, cut2)
        cnt[i] = k


@njit(cache=True, inline="always")
def _nearer(x, i, j, best2):
    rx = x[i, 0] - x[j, 0]
    ry = x[i, 1] - x[j, 1]
    rz = x[i, 2] - x[j, 2]
    r2 = rx * rx + ry * ry + rz * rz
    return r2 if (j != i and r2 < best2) else best2


@njit(parallel=True, cache=True)
def clearance_dense(x, idx, h, reach, box, cell_start, out):
    """``out[q]``: distance from particle ``idx[q]`` to its nearest other particle, at most
    ``reach`` (the cap: nothing nearer), from the dense cell ranges (``spatial_keys``).
    For the few particles with no neighbour within ``h`` (the CFL's free particles)."""
    nx = box[3]
    ny = box[4]
    nz = box[5]
    nty = (ny + TILE - 1) // TILE
    m = np.int64(math.ceil(reach / h))
    inv_h = 1.0 / h
    for q in prange(idx.shape[0]):
        i = idx[q]
        cx = np.int64(math.floor(x[i, 0] * inv_h)) - box[0]
        cy = np.int64(math.floor(x[i, 1] * inv_h)) - box[1]
        cz = np.int64(math.floor(x[i, 2] * inv_h)) - box[2]
        best2 = reach * reach
        x0 = max(cx - m, 0)
        x1 = min(cx + m, nx - 1)
        if x0 <= x1:
            for z in range(max(cz - m, 0), min(cz + m + 1, nz)):
                for y in range(max(cy - m, 0), min(cy + m + 1, ny)):
                    row = _row(y, z, nty) * nx
                    for j in range(cell_start[row + x0], cell_start[row + x1 + 1]):
                        best2 = _nearer(x, i, j, best2)
        out[q] = math.sqrt(best2)


@njit(parallel=True, cache=True)
def clearance_hash(x, idx, h, reach, n_h, cell_start, order, out):
    """``clearance_dense`` from the hash table (a bucket visited twice when two cells share
    it only repeats distance tests)."""
    m = np.int64(math.ceil(reach / h))
    inv_h = 1.0 / h
    for q in prange(idx.shape[0]):
        i = idx[q]
        cx = np.int64(math.floor(x[i, 0] * inv_h))
        cy = np.int64(math.floor(x[i, 1] * inv_h))
        cz = np.int64(math.floor(x[i, 2] * inv_h))
        best2 = reach * reach
        for dz in range(-m, m + 1):
            for dy in range(-m, m + 1):
                for dx in range(-m, m + 1):
                    b = cell_hash(cx + dx, cy + dy, cz + dz, n_h)
                    for p in range(cell_start[b], cell_start[b + 1]):
                        best2 = _nearer(x, i, order[p], best2)
        out[q] = math.sqrt(best2)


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


def _reuse(old, like):
    """``old`` where it has ``like``'s shape, else a new array like it."""
    return old if old is not None and old.shape == like.shape else np.empty_like(like)


class HashGrid:
    """The spatial hash and neighbour lists with their buffers (reused from step to step).

    After ``build``: ``nbr``/``cnt`` the full lists (self included), or with ``half``
    (``build(half=True)`` on dense cell order) the half lists (``build_half_list_dense``):
    row i of ``hnbr`` holds ``hcnt[i]`` pairs scattered to j, then ``hone[i]`` one-sided
    entries; ``rows`` (runs + 1) the particles of each run, one per thread, and ``scatter(c)``
    the passes' accumulators. Either way ``deg`` (n,) is each particle's neighbour count in
    the full sense, self included. With ``cut`` < h (a Verlet skin) these are the pairs within
    ``cut`` of the last ``build`` or ``refine``, taken from the lists as built (to h), which
    are kept apart.
    """

    MAX_CAPACITY = 1024
    HALF_WIDTH = 0.6  # the half lists' first row width, as a share of the capacity (fitted)
    # FITTED_ROWS: after a half build whose rows are more than 2 entries wider than the
    # longest row plus a slack (max(4, longest / 8)), the next build narrows them to that; a
    # longer row widens them again (``_build_half``, to 1.25x the row, rebuilding that step).
    # A pass reads only a row's entries, but the padding is memory the passes stream. Peer dam
    # break, its state at t = 0.35 s (longest row 36, 15.2 entries on average), the whole step
    # against rows of 45 (medians of paired blocks of 10 steps in one process): 0.83-0.96x at
    # width 40 (fitted: 0.927x over 24 blocks), 1.17x at 48, 1.54x at 64. Over its whole
    # second: widths 32-47 (median 39), 7 changes and 6 rebuilds in 726 steps.

    def __init__(self, n: int, h: float, capacity: int, grow: bool = False,
                 cut: float | None = None):
        """``grow``: on overflow, reallocate with room for the densest particle (up to
        ``MAX_CAPACITY``, with one warning) instead of raising; the capacity was derived, not
        set by the user. ``cut`` (< h): the lists are built to reach h (the cell size) and
        kept, and ``refine`` gives the pairs within ``cut`` at the positions of the moment
        (the lists of a Verlet skin, ``FluidSolver.neighbors``)."""
        self.h = float(h)
        self.cut = float(cut) if cut else self.h
        self.capacity = int(capacity)
        self.grow = grow
        self.resize(n)

    def resize(self, n: int):
        self.n = n
        self.n_h = next_prime(2 * max(n, 1))
        self.keys = np.empty(n, np.int64)
        self.cell_start = np.zeros(self.n_h + 1, np.int64)
        self.order = np.empty(n, np.int64)
        self.spatial_start = np.zeros(1, np.int64)
        self.box = np.zeros(6, np.int64)
        self.chunk_bounds = np.zeros(n // PARTICLE_CHUNK + 2, np.int64)
        self.dense_cells = -1
        self.used_dense = False
        self.half = False
        # full lists, allocated at the first full build (a half-list solver never needs them)
        self.nbr = np.empty((0, self.capacity), INDEX)
        self.cnt = np.zeros(n, np.int32)
        self.hnbr = np.empty((0, 0), INDEX)
        self.hcnt = np.zeros(n, np.int32)
        self.deg = self.cnt
        self.hone = np.zeros(n, np.int32)
        self.rows = np.zeros(2, np.int64)
        self._acc = np.zeros(0)
        self._incoming = np.zeros(n, np.int32)
        self._foreign = np.zeros((0, 0, 2), INDEX)
        self._n_foreign = np.zeros(0, np.int64)
        self._longest = np.zeros(0, np.int64)
        self._fit_width = 0  # the half rows' width for the next build (FITTED_ROWS), 0: keep
        self.overflow = np.zeros(2, np.int64)
        self._kept = None  # the lists as built, (nbr, cnt, one) or (nbr, cnt), when ``cut`` < h

    def spatial_order(self, x):
        """Order that puts particles into cell order (x fastest), for the reorder; the hash
        order when the particles are too spread out for a dense cell index."""
        if x.shape[0] != self.n:
            self.resize(x.shape[0])
        cells = spatial_keys(x, 1.0 / self.h, self.keys, self.box)
        self.dense_cells = cells
        if cells < 0:
            return self.sort(x)
        if self.spatial_start.shape[0] < cells + 1:
            self.spatial_start = np.zeros(2 * cells + 1, np.int64)
        counting_sort(self.keys, self.spatial_start[: cells + 1], self.order)
        return self.order

    def sort(self, x):
        """Hash every particle and counting-sort; returns ``order`` (x[order] is table order)."""
        if x.shape[0] != self.n:
            self.resize(x.shape[0])
        compute_keys(x, 1.0 / self.h, self.n_h, self.keys)
        counting_sort(self.keys, self.cell_start, self.order)
        return self.order

    def build(self, x, dense: bool = False, half: bool = False):
        """Neighbour lists of the particles at ``x``.

        ``dense``: ``x`` was just put into the order of ``spatial_order`` (and that order was
        dense), so the dense cell ranges serve; otherwise the report's hash table is built.
        ``half``: half lists (``build_half_list_dense``) where the order is dense; ``half``
        afterwards says which were built (the hash table gives full lists). With ``cut`` < h
        the lists as built are kept apart and ``refine`` gives those within ``cut``.
        """
        self._build(x, dense, half)
        if self.cut < self.h:
            built = (self.hnbr, self.hcnt, self.hone) if self.half else (self.nbr, self.cnt)
            spare = self._kept or ()
            self._kept = built
            # the refined lists go into the last build's arrays where they have the shapes
            out = [_reuse(spare[k] if k < len(spare) else None, b) for k, b in enumerate(built)]
            if self.half:
                self.hnbr, self.hcnt, self.hone = out
            else:
                self.nbr, self.cnt = out
                self.deg = self.cnt
            self.refine(x)

    def refine(self, x):
        """The kept lists' pairs within ``cut`` at ``x`` into the lists the passes read
        (``cut`` < h only)."""
        if self.half:
            knbr, kcnt, kone = self._kept
            refine_half_lists(x, self.cut, self.rows, knbr, kcnt, kone, self.hnbr, self.hcnt,
                              self.hone, self._incoming, self.deg)
        else:
            knbr, kcnt = self._kept
            refine_lists(x, self.cut, knbr, kcnt, self.nbr, self.cnt)

    def _build(self, x, dense: bool = False, half: bool = False):
        self.overflow[0] = 0
        self.used_dense = bool(dense and self.dense_cells >= 0)
        self.half = bool(half and self.used_dense)
        if self.half:
            return self._build_half(x)
        if self.nbr.shape[0] != self.n:
            self.nbr = np.empty((self.n, self.capacity), INDEX)
        self.deg = self.cnt
        if self.used_dense:
            starts = self.spatial_start[: self.dense_cells + 1]
            m = balanced_cell_chunks(starts, PARTICLE_CHUNK, self.chunk_bounds)
            build_neighbor_list_dense(x, self.h, self.box, starts, self.chunk_bounds[: m + 1],
                                      self.nbr, self.cnt, self.overflow)
        else:
            self.sort(x)
            build_neighbor_list(x, self.h, self.n_h, self.cell_start, self.order, self.nbr,
                                self.cnt, self.overflow)
        if self._overflowed(int(self.overflow[0])):
            self.nbr = np.empty((self.n, self.capacity), INDEX)
            return self._build(x, dense)

    def _overflowed(self, need: int, stacklevel: int = 4) -> bool:
        """``need`` neighbours (0: none over) against the capacity: False when they fit;
        True once the capacity has grown for them (``grow``, one warning); else raises."""
        if need <= 0:
            return False
        if self.grow and need <= self.MAX_CAPACITY:
            self.capacity = min(self.MAX_CAPACITY, max(2 * self.capacity, need + need // 4))
            import warnings
            warnings.warn(f"a particle has {need} neighbours (over-compressed fluid): neighbour "
                          f"capacity raised to {self.capacity}", RuntimeWarning,
                          stacklevel=stacklevel)
            return True
        raise NeighborOverflow(
            f"a particle has {need} neighbours, more than the capacity "
            f"fluid.max_neighbors = {self.capacity}: the fluid is over-compressed "
            f"(raise max_neighbors or lower the time step)")

    def _build_half(self, x):
        n = self.n
        width = self.hnbr.shape[1]
        if self.hnbr.shape[0] != n or width == 0:
            width = max(8, int(self.HALF_WIDTH * self.capacity))
            self.hnbr = np.empty((n, width), INDEX)
        elif self._fit_width and self._fit_width != width:
            width = self._fit_width
            self.hnbr = np.empty((n, width), INDEX)
        self._fit_width = 0
        runs = numba.get_num_threads()
        if self._foreign.shape[0] != runs:
            self._foreign = np.zeros((runs, n // 8 + 1024, 2), INDEX)
            self._n_foreign = np.zeros(runs, np.int64)
            self._longest = np.zeros(runs, np.int64)
        if self._incoming.shape[0] != n:
            self._incoming = np.zeros(n, np.int32)
            self.hone = np.zeros(n, np.int32)
        if self.deg is self.cnt or self.deg.shape[0] != n:
            self.deg = np.zeros(n, np.int32)
        starts = self.spatial_start[: self.dense_cells + 1]
        m = balanced_cell_chunks(starts, PARTICLE_CHUNK, self.chunk_bounds)
        bounds = self.chunk_bounds[: m + 1]
        self.overflow[:] = 0
        build_half_list_dense(x, self.h, self.box, starts, bounds, self.hnbr, self.hcnt,
                              self.hone, self._incoming, self._foreign, self._n_foreign,
                              self.overflow)
        if self.overflow[1] == 0:
            add_one_sided(starts, bounds, self.hnbr, self.hcnt, self.hone, self._incoming,
                          self._foreign, self._n_foreign, self.deg, self.overflow,
                          self._longest)
        need, queued = int(self.overflow[0]), int(self.overflow[1])
        if need or queued:
            self._incoming[:] = 0
            if queued:  # more boundary pairs than the queue holds: a longer queue
                self._foreign = np.zeros((runs, queued + queued // 4, 2), INDEX)
            if need:
                # a row longer than the width: widen it silently (the capacity counts full
                # neighbours, checked below), unless the row alone is over the capacity
                if need + 1 > self.capacity:
                    self._overflowed(need + 1, stacklevel=5)
                self.hnbr = np.empty((n, min(max(need + need // 4, width + 1),
                                             self.MAX_CAPACITY)), INDEX)
            return self._build_half(x)
        if self.rows.shape[0] != runs + 1:
            self.rows = np.zeros(runs + 1, np.int64)
        run_starts(starts, bounds, self.rows)
        # FITTED_ROWS: rows wider than the longest plus a slack are narrowed at the next build
        longest = int(self._longest.max()) if n else 0
        fit = max(8, longest + max(4, longest // 8))
        if width > fit + 2:
            self._fit_width = fit
        most = int(self.deg.max()) if n else 0
        if most > self.capacity:
            self._overflowed(most, stacklevel=5)  # raises, or raises the capacity (the
            # half lists hold them all already)

    def scatter(self, components: int):
        """Zeroed accumulators (n, components) of a pass over the half lists (each run writes
        its own particles' rows only); the pass leaves them zero."""
        size = self.n * components
        if self._acc.shape[0] < size:
            self._acc = np.zeros(size)
        return self._acc[:size].reshape(self.n, components)

    def clearance(self, x, idx, reach: float, out):
        """Distance from each particle ``idx[q]`` to its nearest other particle, capped at
        ``reach``, into ``out`` (the structure of the last ``build`` at the same ``x``)."""
        if self.used_dense:
            clearance_dense(x, idx, self.h, reach, self.box,
                            self.spatial_start[: self.dense_cells + 1], out)
        else:
            clearance_hash(x, idx, self.h, reach, self.n_h, self.cell_start, self.order, out)

    @property
    def pairs(self) -> int:
        """Neighbour pairs as the full lists count them (each pair twice, self once)."""
        return int(self.deg.sum())
