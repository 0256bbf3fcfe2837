"""Wall data shared by the SPH passes and the contact resolution (no PyBullet here).

Every collider ``c`` answers, for every particle ``i``, the distance ``d[c, i]`` from the particle
centre to its surface (``FAR`` when beyond the kernel support), the outward unit normal
``n[c, i]`` and the surface velocity ``v[c, i]`` there. The same answer serves three uses:

1. contacts: a particle with ``d < r`` is moved out along ``n`` and its velocity reflected;
2. density: the wall's volume inside the kernel support, ``rho0 Phi(d)``;
3. pressure: the wall's pressure force ``-2 p/rho^2 rho0 Phi'(d) n`` and its reaction on bodies.

Why a distance map and not boundary particles (issue 5): PyBullet answers distance and normal
for any shape, primitive or concave mesh, with ``getClosestPoints``; boundary particles would
need our own sampling of every shape's surface (meshes, primitives, URDF scaling) and a fluid
particle would see ~40 boundary neighbours at a wall (measured: 26 fluid neighbours at h = 2 s),
doubling the neighbour work there, while the distance map costs one table lookup per collider.
The flat-wall approximation of ``Phi`` (Koschier & Bender 2017 reduce to it for planes) errs
only at edges and corners, where a particle sees the nearest of the collider's faces.

The cached mode samples the closest-point answers once on a grid in the body frame and looks
them up here by trilinear interpolation (``lookup_grid``); the grid is built in ``colliders``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

FAR = 1.0e30


class WallData:
    """Per-collider wall answers for N particles: d (C, N), n (C, N, 3), v (C, N, 3)."""

    def __init__(self, n_colliders: int, n_particles: int):
        self.d = np.full((n_colliders, n_particles), FAR)
        self.n = np.zeros((n_colliders, n_particles, 3))
        self.v = np.zeros((n_colliders, n_particles, 3))

    @property
    def count(self) -> int:
        return self.d.shape[0]

    def reorder(self, order, scratch_d, scratch_v3):
        for c in range(self.count):
            reorder_wall(self.d[c], self.n[c], self.v[c], order, scratch_d, scratch_v3)


@njit(parallel=True, cache=True)
def reorder_wall(d, n, v, order, sd, sv):
    m = order.shape[0]
    for i in prange(m):
        sd[i] = d[order[i]]
    for i in prange(m):
        d[i] = sd[i]
    for i in prange(m):
        for k in range(3):
            sv[i, k] = n[order[i], k]
    for i in prange(m):
        for k in range(3):
            n[i, k] = sv[i, k]
    for i in prange(m):
        for k in range(3):
            sv[i, k] = v[order[i], k]
    for i in prange(m):
        for k in range(3):
            v[i, k] = sv[i, k]


@njit(parallel=True, cache=True, fastmath=True)
def lookup_grid(x, pos, rot, lin_vel, ang_vel, lo, hi, origin, cell, dist, normal, band,
                out_d, out_n, out_v, cand):
    """Cached-mode wall query of one collider for every particle.

    Broad phase: a particle outside the world AABB [lo, hi] (already widened by the margin)
    gets ``FAR``. Otherwise ``x`` goes into the body frame (``rot`` is body-to-world), the grid
    (origin, cell size, node arrays ``dist`` (nx, ny, nz) and ``normal`` (nx, ny, nz, 3)) is
    interpolated trilinearly, and the normal goes back to the world frame. ``cand[0]`` counts the
    particles that passed the broad phase.
    """
    nx = dist.shape[0]
    ny = dist.shape[1]
    nz = dist.shape[2]
    count = 0
    for i in prange(x.shape[0]):
        out_d[i] = FAR
        x0 = x[i, 0]
        x1 = x[i, 1]
        x2 = x[i, 2]
        if x0 < lo[0] or x1 < lo[1] or x2 < lo[2] or x0 > hi[0] or x1 > hi[1] or x2 > hi[2]:
            continue
        count += 1
        r0 = x0 - pos[0]
        r1 = x1 - pos[1]
        r2 = x2 - pos[2]
        # local = rot^T r
        l0 = rot[0, 0] * r0 + rot[1, 0] * r1 + rot[2, 0] * r2
        l1 = rot[0, 1] * r0 + rot[1, 1] * r1 + rot[2, 1] * r2
        l2 = rot[0, 2] * r0 + rot[1, 2] * r1 + rot[2, 2] * r2
        g0 = (l0 - origin[0]) / cell
        g1 = (l1 - origin[1]) / cell
        g2 = (l2 - origin[2]) / cell
        if g0 < 0.0 or g1 < 0.0 or g2 < 0.0 or g0 > nx - 1 or g1 > ny - 1 or g2 > nz - 1:
            continue
        i0 = min(int(g0), nx - 2)
        i1 = min(int(g1), ny - 2)
        i2 = min(int(g2), nz - 2)
        f0 = g0 - i0
        f1 = g1 - i1
        f2 = g2 - i2
        dd = 0.0
        m0 = 0.0
        m1 = 0.0
        m2 = 0.0
        for c in range(8):
            a = c & 1
            b = (c >> 1) & 1
            e = (c >> 2) & 1
            w = (f0 if a else 1.0 - f0) * (f1 if b else 1.0 - f1) * (f2 if e else 1.0 - f2)
            dd += w * dist[i0 + a, i1 + b, i2 + e]
            m0 += w * normal[i0 + a, i1 + b, i2 + e, 0]
            m1 += w * normal[i0 + a, i1 + b, i2 + e, 1]
            m2 += w * normal[i0 + a, i1 + b, i2 + e, 2]
        if dd >= band:
            continue
        nn = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        if nn <= 0.0:
            continue
        m0 /= nn
        m1 /= nn
        m2 /= nn
        out_d[i] = dd
        w0 = rot[0, 0] * m0 + rot[0, 1] * m1 + rot[0, 2] * m2
        w1 = rot[1, 0] * m0 + rot[1, 1] * m1 + rot[1, 2] * m2
        w2 = rot[2, 0] * m0 + rot[2, 1] * m1 + rot[2, 2] * m2
        out_n[i, 0] = w0
        out_n[i, 1] = w1
        out_n[i, 2] = w2
        # surface velocity of the body at the particle's closest surface point
        s0 = r0 - dd * w0
        s1 = r1 - dd * w1
        s2 = r2 - dd * w2
        out_v[i, 0] = lin_vel[0] + ang_vel[1] * s2 - ang_vel[2] * s1
        out_v[i, 1] = lin_vel[1] + ang_vel[2] * s0 - ang_vel[0] * s2
        out_v[i, 2] = lin_vel[2] + ang_vel[0] * s1 - ang_vel[1] * s0
    cand[0] = count


@njit(parallel=True, cache=True)
def broad_phase(x, lo, hi, mask):
    """mask[i] = particle i lies in the widened AABB [lo, hi]; returns how many do."""
    count = 0
    for i in prange(x.shape[0]):
        inside = (x[i, 0] >= lo[0] and x[i, 1] >= lo[1] and x[i, 2] >= lo[2]
                  and x[i, 0] <= hi[0] and x[i, 1] <= hi[1] and x[i, 2] <= hi[2])
        mask[i] = inside
        if inside:
            count += 1
    return count
