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

Edges and corners (``sph_distance``): a particle in a concave edge of a tank sees two faces,
but the nearest-face distance counts only one (measured: 10% short of rest density along the
floor-wall edges, 19% in the corners, and the corners pumped energy into water at rest). So for
colliders made of primitives (signed distances) the grid also stores an *equivalent-plane
distance* ``ds``: the distance of the flat wall that hides the same kernel volume as the real
solid, ``Phi(ds) = Phi(d) V(x) / Phi_c(d)``, with ``V(x)`` the kernel integral over the solid
(Bender et al. 2019 volume maps, by quadrature on the distance grid) and ``Phi_c`` its flat-wall
value by the same quadrature; ``ds = d`` on flat faces and the SPH terms read ``ds`` in place of ``d``
(measured, rest lattice at 12.5 mm: faces +0.03%, edges -4.4%, corners -9.0%). Meshes (unsigned
distances from PyBullet's two-sided triangles) keep ``ds = d``.

The cached mode samples the closest-point answers once on a grid in the body frame and looks
them up here by trilinear interpolation (``lookup_grid``); the grid is built in ``colliders``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .neighbors import gather, gather_rows

FAR = 1.0e30


class WallData:
    """Per-collider wall answers for N particles, SI units:

    d   (C, N)     distance of the particle centre to the surface, m (FAR beyond the support)
    ds  (C, N)     equivalent-plane distance for the SPH wall terms, m (= d on flat faces)
    g   (C, N, 3)  gradient of ds (= n on flat faces): the SPH wall force is along Phi'(ds) g,
                   the exact gradient of the wall density rho0 Phi(ds), so it does no net work
    n   (C, N, 3)  outward unit normal, world frame
    v   (C, N, 3)  surface velocity at the closest point, m/s
    """

    def __init__(self, n_colliders: int, n_particles: int):
        self.d = np.full((n_colliders, n_particles), FAR)
        self.ds = np.full((n_colliders, n_particles), FAR)  # SPH (equivalent-plane) distance
        self.g = np.zeros((n_colliders, n_particles, 3))  # grad ds (= n on flat faces)
        self.n = np.zeros((n_colliders, n_particles, 3))
        self.v = np.zeros((n_colliders, n_particles, 3))

    @property
    def count(self) -> int:
        return self.d.shape[0]

    def reorder(self, order, scratch_d, scratch_v3):
        """Put every per-particle row into ``order`` (the particles' new order)."""
        for c in range(self.count):
            for arr in (self.d[c], self.ds[c]):
                gather(arr, order, scratch_d)
                arr[:] = scratch_d
            for arr in (self.n[c], self.g[c], self.v[c]):
                gather_rows(arr, order, scratch_v3)
                arr[:] = scratch_v3

    def resize(self, n_colliders: int, n_particles: int):
        self.__init__(n_colliders, n_particles)


@njit(cache=True, fastmath=True, inline="always")
def _locate(g, n):
    """Cell index and fraction of grid coordinate ``g`` (0 <= g <= n - 1) on an axis of n nodes."""
    i = min(int(g), n - 2)
    return i, g - i


@njit(parallel=True, cache=True, fastmath=True)
def lookup_grid(x, pos, rot, lin_vel, ang_vel, lo, hi, origin, cell, dist, sdist, normal, band,
                out_d, out_ds, out_n, out_g, out_v, cand):
    """Cached-mode wall query of one collider for every particle.

    Broad phase: a particle outside the world AABB [lo, hi] (already widened by the margin)
    gets ``FAR``. Otherwise ``x`` goes into the body frame (``rot`` is body-to-world), the grid
    (origin, cell size, node arrays ``dist`` (nx, ny, nz) and ``normal`` (nx, ny, nz, 3)) is
    looked up: the distance as the smallest tangent plane of the cell's 8 nodes, the normal and
    the equivalent-plane correction ``sdist - dist`` trilinearly; the normal goes back to the
    world frame. ``cand[0]`` counts the
    particles that passed the broad phase.
    """
    nx = dist.shape[0]
    ny = dist.shape[1]
    nz = dist.shape[2]
    count = 0
    for i in prange(x.shape[0]):
        out_d[i] = FAR
        out_ds[i] = FAR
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
        i0, f0 = _locate(g0, nx)
        i1, f1 = _locate(g1, ny)
        i2, f2 = _locate(g2, nz)
        # distance: the smallest of the 8 corner nodes' tangent planes, d_k + n_k.(x - x_k),
        # exact on faces and in concave edges (where trilinear interpolation of the kinked
        # distance field halves it and contacts would shove particles into the fluid);
        # grad d: the normal of that nearest plane (on a concave edge's bisector, where d has a
        # kink, one of the two faces; a soft-min blend was measured worse).
        # Near a convex edge (a body's) the smallest plane underestimates the distance (a
        # particle beside a face reads the tilted plane of a node past the edge: 0.35 r for a
        # particle r from the face); there the distance is convex, trilinear interpolation lies
        # above it and every tangent plane below it, so the largest plane is used. Trilinear
        # above the smallest plane tells a convex place from a concave one.
        dd = 1.0e30
        dx = -1.0e30
        dt = 0.0
        x0n = 0.0
        x1n = 0.0
        x2n = 0.0
        ds = 0.0
        q0 = 0.0  # grad of the trilinear correction, per cell
        q1 = 0.0
        q2 = 0.0
        p0 = 0.0
        p1 = 0.0
        p2 = 0.0
        m0 = 0.0
        m1 = 0.0
        m2 = 0.0
        for c in range(8):
            a = c & 1
            b = (c >> 1) & 1
            e = (c >> 2) & 1
            w = (f0 if a else 1.0 - f0) * (f1 if b else 1.0 - f1) * (f2 if e else 1.0 - f2)
            dk = dist[i0 + a, i1 + b, i2 + e]
            n0 = normal[i0 + a, i1 + b, i2 + e, 0]
            n1 = normal[i0 + a, i1 + b, i2 + e, 1]
            n2 = normal[i0 + a, i1 + b, i2 + e, 2]
            pk = dk + cell * (n0 * (f0 - a) + n1 * (f1 - b) + n2 * (f2 - e))
            if pk < dd:
                dd = pk
                p0 = n0
                p1 = n1
                p2 = n2
            dt += w * dk
            if pk > dx and dk < band and n0 * n0 + n1 * n1 + n2 * n2 > 0.25:
                dx = pk
                x0n = n0
                x1n = n1
                x2n = n2
            ck = sdist[i0 + a, i1 + b, i2 + e] - dk
            ds += w * ck
            q0 += (1.0 if a else -1.0) * (f1 if b else 1.0 - f1) * (f2 if e else 1.0 - f2) * ck
            q1 += (f0 if a else 1.0 - f0) * (1.0 if b else -1.0) * (f2 if e else 1.0 - f2) * ck
            q2 += (f0 if a else 1.0 - f0) * (f1 if b else 1.0 - f1) * (1.0 if e else -1.0) * ck
            m0 += w * n0
            m1 += w * n1
            m2 += w * n2
        if dt > dd + 1e-6 * cell and dx > dd:
            dd = min(dx, dt)
            p0 = x0n
            p1 = x1n
            p2 = x2n
        ds += dd
        if dd >= band:
            continue
        nn = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        if nn <= 0.0:
            continue
        m0 /= nn
        m1 /= nn
        m2 /= nn
        out_d[i] = dd
        out_ds[i] = ds
        w0 = rot[0, 0] * m0 + rot[0, 1] * m1 + rot[0, 2] * m2
        w1 = rot[1, 0] * m0 + rot[1, 1] * m1 + rot[1, 2] * m2
        w2 = rot[2, 0] * m0 + rot[2, 1] * m1 + rot[2, 2] * m2
        out_n[i, 0] = w0
        out_n[i, 1] = w1
        out_n[i, 2] = w2
        p0 += q0 / cell
        p1 += q1 / cell
        p2 += q2 / cell
        out_g[i, 0] = rot[0, 0] * p0 + rot[0, 1] * p1 + rot[0, 2] * p2
        out_g[i, 1] = rot[1, 0] * p0 + rot[1, 1] * p1 + rot[1, 2] * p2
        out_g[i, 2] = rot[2, 0] * p0 + rot[2, 1] * p1 + rot[2, 2] * p2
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


# --- volume maps: the equivalent-plane distance of edges and corners ----------------------

def quadrature(h: float, kernel_w, n: int = 12):
    """Offsets (Q, 3) and weights (Q,) of a cubic lattice quadrature of ``kernel_w(r)`` over the
    ball of radius h, step 2h/n, normalised so the weights sum to 1 (a point deep inside a solid
    sees volume 1)."""
    step = 2.0 * h / n
    a = (np.arange(n) + 0.5) * step - h
    o = np.stack(np.meshgrid(a, a, a, indexing="ij"), axis=-1).reshape(-1, 3)
    r = np.linalg.norm(o, axis=1)
    keep = r < h
    w = np.array([kernel_w(ri) for ri in r[keep]])
    return np.ascontiguousarray(o[keep]), np.ascontiguousarray(w / w.sum())


@njit(cache=True, fastmath=True, inline="always")
def _trilinear(f, g0, g1, g2, outside):
    nx, ny, nz = f.shape
    if g0 < 0.0 or g1 < 0.0 or g2 < 0.0 or g0 > nx - 1 or g1 > ny - 1 or g2 > nz - 1:
        return outside
    i0, f0 = _locate(g0, nx)
    i1, f1 = _locate(g1, ny)
    i2, f2 = _locate(g2, nz)
    s = 0.0
    for c in range(8):
        a = c & 1
        b = (c >> 1) & 1
        e = (c >> 2) & 1
        w = (f0 if a else 1.0 - f0) * (f1 if b else 1.0 - f1) * (f2 if e else 1.0 - f2)
        s += w * f[i0 + a, i1 + b, i2 + e]
    return s


@njit(parallel=True, cache=True)
def _trilinear_grid(f, g, out_value=1.0e30):
    """f interpolated at the (M, 3) fractional node coordinates g."""
    out = np.empty(g.shape[0])
    for m in prange(g.shape[0]):
        out[m] = _trilinear(f, g[m, 0], g[m, 1], g[m, 2], out_value)
    return out


@njit(parallel=True, cache=True, fastmath=True)
def volume_map(dist, cell, h, step, offsets, weights, out):
    """V(x) = int_solid W(x - y) dy at every grid node, by the quadrature (offsets, weights);
    the solid's indicator from the signed distance with a linear ramp one quadrature ``step`` wide.
    Nodes at d >= h get 0, d <= -h get 1."""
    nx, ny, nz = dist.shape
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                d = dist[i, j, k]
                if d >= h:
                    out[i, j, k] = 0.0
                    continue
                if d <= -h:
                    out[i, j, k] = 1.0
                    continue
                s = 0.0
                for q in range(weights.shape[0]):
                    dq = _trilinear(dist, i + offsets[q, 0] / cell, j + offsets[q, 1] / cell,
                                    k + offsets[q, 2] / cell, 1.0e30)
                    chi = 0.5 - dq / step
                    if chi > 1.0:
                        chi = 1.0
                    if chi > 0.0:
                        s += weights[q] * chi
                out[i, j, k] = s


def sph_distance(dist: np.ndarray, cell: float, h: float, kernel_w, phi: np.ndarray) -> np.ndarray:
    """The equivalent-plane distance ``ds`` on the grid nodes (see the module docstring).

    dist      signed distance grid (negative inside), m
    kernel_w  W(r) of the density kernel; phi: its ghost-lattice flat-wall table over [0, h]
              (``kernels.wall_tables``)
    """
    n = 12
    offsets, weights = quadrature(h, kernel_w, n)
    vol = np.empty_like(dist)
    volume_map(dist, cell, h, 2.0 * h / n, offsets, weights, vol)
    dd = np.linspace(0.0, h, phi.shape[0])
    d = np.clip(dist, 0.0, h)
    # the same quadrature's value for a flat wall, so the ratio is exactly 1 on flat faces
    step = 2.0 * h / n
    chi = np.clip(0.5 - (dd[:, None] + offsets[None, :, 2]) / step, 0.0, 1.0)
    flat = np.interp(d, dd, chi @ weights)
    ratio = np.where(flat > 1e-4, vol / np.maximum(flat, 1e-4), 1.0)
    ratio = np.clip(ratio, 0.0, 4.0)
    target = np.clip(np.interp(d, dd, phi) * ratio, 0.0, phi[0])
    # phi decreases from phi[0] at d = 0 to 0 at d = h: invert it by interpolation
    ds = np.interp(target, phi[::-1], dd[::-1])
    band = (dist > 0.0) & (dist < h)
    return np.ascontiguousarray(np.where(band, ds, dist))


# -- oriented triangle meshes ----------------------------------------------------------------

@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _closest_on_triangle(p, a, b, c):
    """The point of triangle (a, b, c) nearest to ``p`` (Ericson 2005, Real-Time Collision
    Detection, sec. 5.1.5: Voronoi regions of the vertices, edges and face)."""
    ab = b - a
    ac = c - a
    d1, d2 = _dot(ab, p - a), _dot(ac, p - a)  # p against the edges, seen from each vertex
    d3, d4 = _dot(ab, p - b), _dot(ac, p - b)
    d5, d6 = _dot(ab, p - c), _dot(ac, p - c)
    if d1 <= 0.0 and d2 <= 0.0:
        return a.copy()
    if d3 >= 0.0 and d4 <= d3:
        return b.copy()
    if d6 >= 0.0 and d5 <= d6:
        return c.copy()
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return a + ab * (d1 / (d1 - d3))
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return a + ac * (d2 / (d2 - d6))
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
    denom = 1.0 / (va + vb + vc)
    return a + ab * (vb * denom) + ac * (vc * denom)


@njit(parallel=True, cache=True)
def mesh_sides(points, tris, normals, tol, dist, front):
    """For each point: ``dist``, the distance to the nearest triangle of ``tris`` (T, 3, 3), and
    ``front`` = 1 when it lies on the side its normal (``normals`` (T, 3), from the winding)
    points to, else 0. Where several triangles are within ``tol`` of the nearest (an edge or
    a vertex), the point is in front when it is in front of any of them, so the concave edges
    of a basin (in front of both faces) and its convex noses (in front of either) read as the
    open side and only a point behind every nearby face reads as behind the surface."""
    n_t = tris.shape[0]
    for k in prange(points.shape[0]):
        p = points[k]
        dt = np.empty(n_t)
        sd = np.empty(n_t)
        best = 1e30
        for t in range(n_t):
            e = p - _closest_on_triangle(p, tris[t, 0], tris[t, 1], tris[t, 2])
            dt[t] = math.sqrt(_dot(e, e))
            sd[t] = _dot(e, normals[t])
            best = min(best, dt[t])
        f = 0
        for t in range(n_t):
            if dt[t] <= best + tol and sd[t] >= -1e-3 * tol:
                f = 1
        dist[k] = best
        front[k] = f
