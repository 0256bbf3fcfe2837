"""Density by the continuity equation with density diffusion (wcsph, ``fluid.density =
"continuity"``).

The density is a state that each step advances by its rate (Monaghan 1992, 2005, sec. 4.2)::

    D rho_i / Dt = m sum_j v_ij . grad W_ij                                  (continuity)
                 + delta (h/2) c0 sum_j 2 (rho_j - rho_i - rho^H_ji) (-W'_ij/r) m/rho_j
                                                                             (density diffusion)
                 + rho0 sum_c Phi'(d_ci) grad d_ci . (v_i - v_c)             (the walls' share)

``v_ij = v_i - v_j``, ``grad W_ij = W'(r)/r x_ij``, ``h/2`` the smoothing length (``h`` is the
support radius here). The diffusion is Molteni & Colagrossi's (2009; the delta-SPH of Antuono et
al. 2010 without its renormalised gradient) with the hydrostatic correction of Fourtakas et al.
(2019): only the density's departure from the hydrostatic difference
``rho^H_ji = rho0 g.(x_j - x_i) / c0^2`` (the linearised Tait density of ``rho0 g`` over the pair)
diffuses, so still water keeps its hydrostatic stratification where the kernel is cut by the
free surface or a wall. It damps the acoustic noise of the pressure (a diffusion of the density,
so of the divergence: a shear flow, whose divergence is nil, is not touched), which is what lets
water at rest stay at rest without artificial viscosity. The walls' term is the time derivative
of their share ``rho0 Phi(d)`` of the summation density (``density``): summation and continuity
agree while the particles move as a continuum. Walls take no part in the diffusion (no flux
through them).

``delta`` is ``fluid.density_diffusion`` (0.1, as DualSPHysics and Antuono et al. 2010).
The density advances by ``rho += dt D rho/Dt`` after the step's forces (``density_step``),
held at ``FLOOR rho0`` from below where negative pressures are clamped (``fluid.
clamp_negative_pressure``, the default; the pressure is 0 below rho0 anyway): a particle thrown
clear of the water would otherwise thin without bound (58 kg/m^3 in SPHERIC test 2), its
volume ``m/rho`` then weighing its neighbours' diffusion and viscosity many times over the
step's bound (with no-slip walls and alpha 0 a particle ran away at 1.2 s). Half of rho0 keeps
those weights within 2x (the diffusion's bound is 3x the acoustic step); a floor at rho0
itself ratchets the free surface's density up (its noise cut on one side): SPHERIC test 2 at
35 mm went from 5.1 to 9.2 cm. The summation's density has its floor in the particle's own
share, ``m W(0)``.
"""
from __future__ import annotations

from numba import njit, prange

from .kernels import accurate_dwdr, pair_r, row3, table_lookup
from .periodic import OPEN, nearest

FLOOR = 0.5  # of rho0: the density's floor where negative pressures are clamped (module doc)


@njit(cache=True, fastmath=True, inline="always")
def _rate_pair(xf, vf, rho, xi, vi, ri, j, m, h, kind, dc, gh, tiny2, per=OPEN):
    """Pair (i, j)'s terms of ``continuity_rate``: (continuity, diffusion of i, diffusion of j)
    without the volumes; ``dc = 2 delta (h/2) c0``, ``gh = rho0 g / c0^2``; the continuity
    term is the same for j, the diffusion's ``-W'/r q`` is j's with q's sign turned and
    ``m/rho_i`` for ``m/rho_j``."""
    rx, ry, rz = nearest(xi[0] - xf[3 * j], xi[1] - xf[3 * j + 1], xi[2] - xf[3 * j + 2], per)
    r, inv = pair_r(rx * rx + ry * ry + rz * rz, tiny2)
    gw = accurate_dwdr(kind, r, h) * inv
    vr = ((vi[0] - vf[3 * j]) * rx + (vi[1] - vf[3 * j + 1]) * ry
          + (vi[2] - vf[3 * j + 2]) * rz)
    # rho_j - rho_i - rho^H_ji, rho^H_ji = rho0 g.(x_j - x_i)/c0^2 = -gh.x_ij
    q = rho[j] - ri + gh[0] * rx + gh[1] * ry + gh[2] * rz
    dq = -dc * gw * q * m
    return m * gw * vr, dq / rho[j], -dq / ri


@njit(cache=True, fastmath=True, inline="always")
def _wall_rate(i, vi, rho0, wall_d, wall_g, wall_v, dphi, h):
    """``rho0 sum_c Phi'(d) grad d . (v_i - v_c)``: the rate of the walls' share of rho_i."""
    s = 0.0
    for c in range(wall_d.shape[0]):
        d = wall_d[c, i]
        if d < h:
            s += table_lookup(dphi, d, h) * (
                wall_g[c, i, 0] * (vi[0] - wall_v[c, i, 0])
                + wall_g[c, i, 1] * (vi[1] - wall_v[c, i, 1])
                + wall_g[c, i, 2] * (vi[2] - wall_v[c, i, 2]))
    return rho0 * s


@njit(parallel=True, cache=True, fastmath=True)
def continuity_rate(x, v, rho, nbr, cnt, m, h, kind, delta, c0, g, rho0, wall_d, wall_g, wall_v,
                    dphi, per, drho):
    """``D rho_i / Dt`` (module doc) over full lists into ``drho`` (kg/m^3/s); ``dphi`` the
    table ``Phi'`` (``kernels.wall_tables``), ``per`` the period (``periodic``)."""
    tiny2 = (1e-9 * h) ** 2
    dc = 2.0 * delta * 0.5 * h * c0
    gh = (rho0 * g[0] / (c0 * c0), rho0 * g[1] / (c0 * c0), rho0 * g[2] / (c0 * c0))
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    for i in prange(x.shape[0]):
        xi = row3(xf, i)
        vi = row3(vf, i)
        ri = rho[i]
        s = 0.0
        for k in range(cnt[i]):
            c, di, _ = _rate_pair(xf, vf, rho, xi, vi, ri, nbr[i, k], m, h, kind, dc, gh, tiny2,
                                  per)
            s += c + di
        drho[i] = s + _wall_rate(i, vi, rho0, wall_d, wall_g, wall_v, dphi, h)


@njit(parallel=True, cache=True, fastmath=True)
def continuity_rate_half(x, v, rho, nbr, cnt, one, rows, m, h, kind, delta, c0, g, rho0, wall_d,
                         wall_g, wall_v, dphi, acc, drho):
    """``continuity_rate`` over half lists (``density.summation_density_half`` explains
    ``cnt``, ``one``, ``rows`` and ``acc``, (n, 1) zeros left zero)."""
    tiny2 = (1e-9 * h) ** 2
    dc = 2.0 * delta * 0.5 * h * c0
    gh = (rho0 * g[0] / (c0 * c0), rho0 * g[1] / (c0 * c0), rho0 * g[2] / (c0 * c0))
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    for q in prange(rows.shape[0] - 1):
        for i in range(rows[q], rows[q + 1]):
            xi = row3(xf, i)
            vi = row3(vf, i)
            ri = rho[i]
            s = 0.0
            own = cnt[i]
            for k in range(own + one[i]):
                j = nbr[i, k]
                c, di, dj = _rate_pair(xf, vf, rho, xi, vi, ri, j, m, h, kind, dc, gh, tiny2)
                s += c + di
                if k < own:  # j's share (the one-sided entries after them: i's only)
                    acc[j, 0] += c + dj
            acc[i, 0] += s
        for i in range(rows[q], rows[q + 1]):
            drho[i] = acc[i, 0] + _wall_rate(i, row3(vf, i), rho0, wall_d, wall_g, wall_v, dphi,
                                             h)
            acc[i, 0] = 0.0


@njit(parallel=True, cache=True, fastmath=True)
def density_step(rho, drho, dt, floor):
    """``rho = max(rho + dt drho, floor)`` in place (``floor``: module doc)."""
    for i in prange(rho.shape[0]):
        rho[i] = max(rho[i] + dt * drho[i], floor)
