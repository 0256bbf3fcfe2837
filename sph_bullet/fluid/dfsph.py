"""Divergence-free SPH (Bender & Koschier 2015, "Divergence-free smoothed particle hydrodynamics",
SCA; and Bender & Koschier 2017 TVCG), with walls from the distance map (Bender et al. 2019).

In normalised density ``rho~ = rho / rho0`` and particle volume ``V = m / rho0``, a pressure
"stiffness" ``k_i`` (m^2/s^2) gives the symmetric acceleration::

    a_i = - sum_j V (k_i + k_j) grad W_ij  -  wk k_i grad Phi_i,   grad Phi = Phi'(ds) g (walls)

By default (wk = 2) the wall mirrors the particle's own stiffness (``k_b = k_i``, the pressure
mirroring of the WCSPH walls): a uniform pressure then exerts no net force next to a wall. With
the one-sided wall term (wk = 1, ``fluid.wall_pressure = "consistent"``, SPlisHSPlasH's form:
the gradient of the energy through the wall's share of the density) the solve needs twice the
pressure at walls (measured: bottom pressure 1.75 x rho0 g H in the hydrostatic tank before the
ghost-lattice walls, +21% with them). Assuming only ``k_i`` acts (the method's Jacobi-like
step), the density change it causes is ``-dt^2 k_i D_i`` with, for ``S = sum_j V grad W_ij``,
``G = grad Phi_i``, ``D_i = (S + wk G).(S + G) + sum_j |V grad W_ij|^2``; with ``alpha_i = 1/D_i``:

- density solve:    ``k_i = max(rho~*_i - 1, 0) alpha_i / dt^2``,
  ``rho~*_i = rho~_i + dt [sum_j V (v_i - v_j).grad W_ij + (v_i - v_wall).grad Phi_i]``,
  iterated until the mean predicted compression is below ``density_tolerance``;
- divergence solve: ``k_i = max(div_i, 0) alpha_i / dt`` with ``div_i`` the bracket above,
  iterated until ``dt * mean(div)`` is below ``divergence_tolerance`` (the compression the
  remaining divergence would cause over the step; SPlisHSPlasH's criterion). An absolute
  0.01 /s before took 32 iterations per step in the peer dam break against 2 for density.

One step: density and alpha at x_t, divergence solve on v_t, non-pressure accelerations
(viscosity, gravity, surface tension, the WCSPH force pass with p = 0), ``v* = v + dt a``,
density solve on v*, ``x += dt v*`` (symplectic Euler, so ``fluid.integrator`` is ignored).

Warm start (``fluid.warm_start``, Bender & Koschier 2017 sec. 4.2): the density solve first
applies a share of the previous step's stiffness (WARM_START, or the key's own share), so in
slowly changing flow it starts near the answer.

Fused passes (positions are fixed until the drift, so every pair sum of a step shares them):
``dfsph_begin`` gives density, alpha, the divergence on v_t and the warm start's velocity
change (which depends on x and k only, so it is added at the kick) in one pass over the pairs;
the force pass returns the divergence its viscosity reads anyway, so the divergence solve's
check after its first iteration costs no pass of its own; and the density solve's minimum
second iteration needs no check after it when the one before met the tolerance. A step that
converges at the minimum iterations makes 7 pair passes instead of 12 (the first pass, one
divergence apply, the force pass, two density stiffness passes and two applies; peer dam break,
125k particles: see docs/performance.md).

Half lists (``cells.build_half_list_dense``, the default without surface tension): every
pass above has a ``_half`` form that evaluates a pair once and adds j's share to j
(docs/performance.md, "Half neighbour lists": the peer dam break 1.24-1.44x against full
lists; the first pass alone 0.8x in one loop, since its stores to j kept the row from
vectorising; in two loops, the pair terms into a row buffer and then j's shares, 1.2x faster:
``forces`` SPLIT_ROWS).

Pair cache: the first pass also stores each pair's ``V W'(r)/r`` (float32, ``PAIR_CACHE``), and
the later passes of the step (the force pass ``dfsph_forces``, every stiffness and apply pass)
read it instead of evaluating the kernel and its square root and division: they become
gathers of the neighbours' x, v or k and a few multiply-adds (peer dam break, the same 0.1 s
from t = 0.35 s against the code before: the step 0.89x, the pressure phase -20%, the force
pass -32%, this pass +15%; the same steps and density error). Surface tension and Kelager's
viscosity keep the WCSPH force pass with p = 0.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .shifting import C_BULK, C_FREE, MAX_SHIFT, shift, shift_coefficient
from .forces import VISC_MODEL, force_pass, viscosity_coefficients
from .periodic import OPEN, nearest
from .kernels import (KERNEL_CUBIC, KERNEL_NAMES, accurate_dwdr, accurate_w,
                      pair_r, row3, table_lookup)


# The warm start applies this share of the last step's stiffness: measured on the peer dam
# break at 0.04 m, 1.0 overshoots (jets at 14 m/s against 8, 1.5x the steps), 0.8 halves the
# density iterations (6.0 -> 2.2) at the same step count, 0.5 saves less (4.4).
WARM_START = 0.8


def warm_share(warm_start) -> float:
    """The share of the last step's stiffness the density solve starts from, for
    ``fluid.warm_start``: true WARM_START, false 0, a number that number."""
    if isinstance(warm_start, bool):
        return WARM_START if warm_start else 0.0
    return float(warm_start)


# MIN_DIVERGENCE_ITERATIONS: the divergence solve makes at least this many iterations, then
# goes on while the divergence exceeds its tolerance. One, as SPlisHSPlasH. In the peer dam break
# v_t meets the tolerance at almost every step, and 0 saves the apply pass there (over the same
# 0.1 s from t = 0.35 s, alternating in one process: 124-131 -> 111-116 ms per step, the same 85
# steps), but over the whole second the splash grew: 1,030 steps against 740 (the fastest
# particle faster) and 469 particles out of the tank against 132-159.
MIN_DIVERGENCE_ITERATIONS = 1


# PAIR_CACHE: the dtype of the per-pair ``V W'(r)/r`` that ``dfsph_begin`` stores for the
# solves' stiffness and apply passes (positions are fixed until the drift, so it holds for the
# whole step). Reading it instead of evaluating the kernel saves each pass its square root,
# division and kernel branch (peer dam break, 125k particles, 2 threads: a stiffness pass
# 13.5 -> 10.0 ms; docs/performance.md). float32 moves the stiffness by under 1e-5 relative
# (tested), far under the density tolerance, and its precision is relative: it does not depend
# on where in the domain the pair is, as float32 positions would.
PAIR_CACHE = np.float32

# LOOP_SPLIT: the stiffness pass takes a row's scattered pairs and its one-sided entries in two
# loops instead of one loop that tests ``k < own`` at every pair: 3.51 -> 3.22 ms (peer dam
# break's state at t = 0.35 s, 125k particles, 2 threads, best of 41, alternating in one
# process). The apply pass (3.50 -> 3.62) and the force pass (7.3 -> 7.5) were slower so and
# keep one loop.

# PAIR_LOOPS: the pair loops below carry no branch (the self pair's r = 0 gives zero through
# ``kernels.pair_r`` and ``r_vec = 0``), so they vectorise as the WCSPH force loop does.

# FLAT_ROWS: the pair loops index x, v and the half passes' accumulators flattened
# (``x.reshape(-1)``, a view: ``xf[3 j + d]``). Numba indexes a 2-D array ``x[j, d]`` with its
# runtime row stride, an integer multiply per array and pair that also holds a register; a
# flat index multiplies by a constant (an address computation). Peer dam break's state at
# t = 0.35 s (117,649 particles, 2 threads, best of 41 alternating in one process): the
# stiffness pass 3.29 -> 3.03 ms, the force pass 6.87 -> 6.45, the apply pass 3.36 -> 3.24,
# the first pass 12.05 -> 11.82; the same sums.


@njit(cache=True, fastmath=True, inline="always")
def _error_stiffness(div, rho_n, alpha, dt, density_mode):
    """(error, stiffness) of one particle from its divergence ``div`` (see the module doc)."""
    if density_mode:
        err = max(rho_n + dt * div - 1.0, 0.0)
        return err, err * alpha / (dt * dt)
    err = max(div, 0.0)
    return err, err * alpha / dt


@njit(cache=True, fastmath=True, inline="always")
def _begin_pair(xf, vf, k_warm, xi, vi, j, ki, vol, h, kind, tiny2, per=OPEN):
    """(W, V W'/r, V grad W (3), |V grad W|^2, divergence term, k_i + k_j) of pair (i, j);
    ``xi``, ``vi``: particle i's x and v as tuples (held in registers: the half-list passes
    store to j between pairs, which would otherwise make every pair reload them). ``xf``,
    ``vf``: x and v flattened (FLAT_ROWS). ``per``: the period of a periodic domain (the
    pair's nearest image, ``periodic``), left at ``OPEN`` by the half-list passes."""
    rx, ry, rz = nearest(xi[0] - xf[3 * j], xi[1] - xf[3 * j + 1], xi[2] - xf[3 * j + 2], per)
    r, inv = pair_r(rx * rx + ry * ry + rz * rz, tiny2)
    gw = vol * accurate_dwdr(kind, r, h) * inv
    gx = gw * rx
    gy = gw * ry
    gz = gw * rz
    d = gx * (vi[0] - vf[3 * j]) + gy * (vi[1] - vf[3 * j + 1]) + gz * (vi[2] - vf[3 * j + 2])
    return (accurate_w(kind, r, h), gw, gx, gy, gz, gx * gx + gy * gy + gz * gz, d,
            ki + k_warm[j])


@njit(cache=True, fastmath=True, inline="always")
def _div_pair(xf, vf, gw_pair, xi, vi, i, j, k, per=OPEN):
    rx, ry, rz = nearest(xi[0] - xf[3 * j], xi[1] - xf[3 * j + 1], xi[2] - xf[3 * j + 2], per)
    return gw_pair[i, k] * ((vi[0] - vf[3 * j]) * rx + (vi[1] - vf[3 * j + 1]) * ry
                            + (vi[2] - vf[3 * j + 2]) * rz)


@njit(cache=True, fastmath=True, inline="always")
def _apply_pair(xf, k_in, gw_pair, xi, i, j, k, ki, per=OPEN):
    gw = (ki + k_in[j]) * gw_pair[i, k]
    rx, ry, rz = nearest(xi[0] - xf[3 * j], xi[1] - xf[3 * j + 1], xi[2] - xf[3 * j + 2], per)
    return gw * rx, gw * ry, gw * rz


@njit(cache=True, fastmath=True, inline="always")
def _force_pair(xf, vf, rho, gw_pair, xi, vi, i, j, k, ri, inv_vol, av, lam, eta2, per=OPEN):
    rx, ry, rz = nearest(xi[0] - xf[3 * j], xi[1] - xf[3 * j + 1], xi[2] - xf[3 * j + 2], per)
    gw = gw_pair[i, k]
    vr = ((vi[0] - vf[3 * j]) * rx + (vi[1] - vf[3 * j + 1]) * ry
          + (vi[2] - vf[3 * j + 2]) * rz)
    c = gw * inv_vol * (av * min(vr, 0.0) + lam * vr) / (
        (rx * rx + ry * ry + rz * rz + eta2) * (ri + rho[j]))
    return c * rx, c * ry, c * rz, gw * vr


@njit(cache=True, fastmath=True, inline="always")
def _begin_finish(i, w, sx, sy, sz, sq, dv, ax, ay, az, ki, m, h, rho0, wall_d, wall_n, phi,
                  dphi, wk, dt, rho, alpha, div, dv_warm, grad_c):
    """Particle i's outputs of the first pass from its pair sums (W, S, sum |V grad W|^2, the
    divergence, sum (k_i + k_j) V grad W) and the walls: rho, alpha, div, dv_warm, and the
    gradient of the normalised density ``grad_c = S + G`` (the shifting's, ``shifting``)."""
    b = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for c in range(wall_d.shape[0]):
        d = wall_d[c, i]
        b += table_lookup(phi, d, h)
        if d < h:
            s = table_lookup(dphi, d, h)
            gx += s * wall_n[c, i, 0]
            gy += s * wall_n[c, i, 1]
            gz += s * wall_n[c, i, 2]
    rho[i] = m * w + rho0 * b
    # walls of weight wk (2 mirrored, k_b = k_i; 1 consistent): D = (S + wk G).(S + G) + sum
    # |V grad W|^2
    den = (sx + wk * gx) * (sx + gx) + (sy + wk * gy) * (sy + gy) \
        + (sz + wk * gz) * (sz + gz) + sq
    alpha[i] = 1.0 / den if den > 1e-9 else 0.0
    div[i] = dv
    dv_warm[i, 0] = -dt * (ax + wk * ki * gx)
    dv_warm[i, 1] = -dt * (ay + wk * ki * gy)
    dv_warm[i, 2] = -dt * (az + wk * ki * gz)
    grad_c[i, 0] = sx + gx
    grad_c[i, 1] = sy + gy
    grad_c[i, 2] = sz + gz


@njit(cache=True, fastmath=True, inline="always")
def _apply_finish(v, i, ax, ay, az, ki, h, wall_d, wall_n, dphi, wk, dt):
    """v_i -= dt (the pairs' sum (ax, ay, az) + the walls' wk k_i grad Phi_i)."""
    if ki != 0.0:
        for c in range(wall_d.shape[0]):
            d = wall_d[c, i]
            if d < h:
                s = wk * ki * table_lookup(dphi, d, h)
                ax += s * wall_n[c, i, 0]
                ay += s * wall_n[c, i, 1]
                az += s * wall_n[c, i, 2]
    v[i, 0] -= dt * ax
    v[i, 1] -= dt * ay
    v[i, 2] -= dt * az


@njit(cache=True, fastmath=True, inline="always")
def _wall_divergence(v, wall_d, wall_n, wall_v, dphi, h, i):
    """The walls' part of particle i's divergence, ``sum_c Phi'(d) (v_i - v_wall).g``."""
    div = 0.0
    for c in range(wall_d.shape[0]):
        d = wall_d[c, i]
        if d < h:
            s = table_lookup(dphi, d, h)
            div += s * ((v[i, 0] - wall_v[c, i, 0]) * wall_n[c, i, 0]
                        + (v[i, 1] - wall_v[c, i, 1]) * wall_n[c, i, 1]
                        + (v[i, 2] - wall_v[c, i, 2]) * wall_n[c, i, 2])
    return div


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_stiffness_from(v, pair_div, vol, rho_n, alpha, wall_d, wall_n, wall_v, dphi, h, dt,
                         density_mode, k_out):
    """``dfsph_stiffness`` from a pair sum already made (``vol * pair_div``, the force pass's
    ``div``): adds the walls, writes ``k``; returns the mean error. No pass over the pairs."""
    n = v.shape[0]
    total = 0.0
    for i in prange(n):
        dv = vol * pair_div[i] + _wall_divergence(v, wall_d, wall_n, wall_v, dphi, h, i)
        err, kk = _error_stiffness(dv, rho_n[i], alpha[i], dt, density_mode)
        k_out[i] = kk
        total += err
    return total / max(n, 1)


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_stiffness(x, v, nbr, cnt, gw_pair, h, rho_n, alpha, wall_d, wall_n, wall_v, dphi,
                    dt, density_mode, per, k_out):
    """Predicted error per particle -> stiffness ``k``; returns the mean error. The pairs'
    ``V W'/r`` from the pair cache of ``dfsph_begin``.

    density_mode: err = rho~ + dt div - 1 (clamped >= 0), k = err alpha / dt^2;
    else:         err = div (clamped >= 0),          k = err alpha / dt.
    """
    n = x.shape[0]
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    total = 0.0
    for i in prange(n):
        xi = row3(xf, i)
        vi = row3(vf, i)
        div = 0.0
        for k in range(cnt[i]):
            div += _div_pair(xf, vf, gw_pair, xi, vi, i, np.intp(nbr[i, k]), k, per)
        div += _wall_divergence(v, wall_d, wall_n, wall_v, dphi, h, i)
        err, kk = _error_stiffness(div, rho_n[i], alpha[i], dt, density_mode)
        k_out[i] = kk
        total += err
    return total / max(n, 1)


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_apply(x, v, nbr, cnt, gw_pair, h, k_in, wall_d, wall_n, dphi, wk, dt, per):
    """v_i -= dt [sum_j V (k_i + k_j) grad W_ij + wk k_i grad Phi_i] (the pairs' ``V W'/r``
    from the pair cache of ``dfsph_begin``)."""
    xf = x.reshape(-1)
    for i in prange(x.shape[0]):
        xi = row3(xf, i)
        ki = k_in[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(cnt[i]):
            fx, fy, fz = _apply_pair(xf, k_in, gw_pair, xi, i, np.intp(nbr[i, k]), k, ki, per)
            ax += fx
            ay += fy
            az += fz
        # v_i is read by neighbours in this pass only through k (not v), so in-place is safe
        _apply_finish(v, i, ax, ay, az, ki, h, wall_d, wall_n, dphi, wk, dt)


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_forces(x, v, rho, nbr, cnt, gw_pair, inv_vol, av, lam, eta2, g, per, a, div):
    """The non-pressure accelerations of the step from the pair cache of ``dfsph_begin``:
    gravity and the WCSPH force pass's artificial (``av = 2 m alpha c0 h/2``) or laminar
    (``lam = 20 nu m``) viscosity (``forces.py``; one of them zero), and into ``div`` the pairs'
    divergence ``sum_j V W'/r (v_i - v_j).(x_i - x_j)``::

        a_i = g + sum_j (av min(v_ij.x_ij, 0) + lam v_ij.x_ij) / ((|x_ij|^2 + eta2)(rho_i + rho_j))
                  W'/r x_ij

    ``wcsph_forces`` with p = 0 to float32 round-off (tested), without its kernel evaluations
    and pressure reads. Writes a, div."""
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    for i in prange(x.shape[0]):
        xi = row3(xf, i)
        vi = row3(vf, i)
        ri = rho[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        dv = 0.0
        for k in range(cnt[i]):
            fx, fy, fz, d = _force_pair(xf, vf, rho, gw_pair, xi, vi, i, np.intp(nbr[i, k]), k,
                                        ri, inv_vol, av, lam, eta2, per)
            ax += fx
            ay += fy
            az += fz
            dv += d
        a[i, 0] = ax + g[0]
        a[i, 1] = ay + g[1]
        a[i, 2] = az + g[2]
        div[i] = dv


# --- half lists (``cells.build_half_list_dense``; ``density.summation_density_half``
# explains ``cnt``, ``one`` and ``rows``): each pair once, its term added to j too where j is in
# the pass's run (``acc`` (n, components), zeros, left zero), the run's particles finished in
# the same thread. ``V grad W_ji = -V grad W_ij``, and (v_i - v_j).grad W_ij is symmetric: j
# receives the same density, squared gradient and divergence terms as i, and minus its gradient
# and pressure terms.


def _first_passes(KIND):
    """``(dfsph_begin, dfsph_begin_half)`` for the kernel ``KIND`` (``kernels.KERNEL_NAMES``),
    which the compiled code holds as a constant (KERNEL_CONSTANT); ``first_pass`` picks them."""

    @njit(parallel=True, cache=True, fastmath=True)
    def dfsph_begin(x, v, nbr, cnt, m, vol, h, rho0, wall_d, wall_n, phi, dphi, wk, k_warm, dt,
                    per, rho, alpha, div, dv_warm, gw_pair, grad_c):
        """The step's first pass over the pairs, at x_t and v_t: density (with self and walls),
        ``alpha = 1 / D`` (module doc), the pairs' part of the divergence ``div`` (the walls' is
        added by ``dfsph_stiffness_from``) and the warm start's velocity change
        ``dv_warm = -dt [sum_j V (k_i + k_j) grad W_ij + wk k_i grad Phi_i]`` for ``k = k_warm``
        (zeros: none). Writes rho, alpha, div, dv_warm, and the pair cache ``gw_pair[i, k] =
        V W'(r)/r`` of pair (i, nbr[i, k]) (so ``V grad W_ij = gw_pair[i, k] (x_i - x_j)``; float32
        or float64, the caller's array decides) for the solves' passes (PAIR_CACHE)."""
        kind = KIND
        tiny2 = (1e-9 * h) ** 2  # the self pair (r = 0) adds nothing, and no branch (PAIR_LOOPS)
        xf = x.reshape(-1)
        vf = v.reshape(-1)
        for i in prange(x.shape[0]):
            xi = row3(xf, i)
            vi = row3(vf, i)
            ki = k_warm[i]
            w = 0.0
            sx = 0.0
            sy = 0.0
            sz = 0.0
            sq = 0.0
            dv = 0.0
            ax = 0.0
            ay = 0.0
            az = 0.0
            for k in range(cnt[i]):
                wij, gw, gx, gy, gz, g2, d, kk = _begin_pair(xf, vf, k_warm, xi, vi,
                                                             np.intp(nbr[i, k]), ki, vol, h,
                                                             kind, tiny2, per)
                gw_pair[i, k] = gw
                w += wij
                sx += gx
                sy += gy
                sz += gz
                sq += g2
                dv += d
                ax += kk * gx
                ay += kk * gy
                az += kk * gz
            _begin_finish(i, w, sx, sy, sz, sq, dv, ax, ay, az, ki, m, h, rho0, wall_d, wall_n, phi,
                          dphi, wk, dt, rho, alpha, div, dv_warm, grad_c)

    @njit(parallel=True, cache=True, fastmath=True)
    def dfsph_begin_half(x, v, nbr, cnt, one, rows, m, vol, h, rho0, wall_d, wall_n, phi,
                         dphi, wk, k_warm, dt, acc, rho, alpha, div, dv_warm, gw_pair,
                         grad_c):
        """``dfsph_begin`` over half lists (``acc`` (n, 9)); the self pair adds ``W(0)``.

        A row takes two loops (``forces`` SPLIT_ROWS): the pair terms into i's sums and a row
        buffer, which vectorises as the full-list pass does, then j's shares from the buffer."""
        kind = KIND
        w0 = accurate_w(kind, 0.0, h)
        tiny2 = (1e-9 * h) ** 2  # two particles at one point add no gradient, as the self pair
        xf = x.reshape(-1)
        vf = v.reshape(-1)
        af = acc.reshape(-1)  # (n, 9) flattened: j's shares at 9 j + c
        for q in prange(rows.shape[0] - 1):
            b = np.empty((7, nbr.shape[1]))  # the row's W, V grad W, |V grad W|^2, div, k_i + k_j
            for i in range(rows[q], rows[q + 1]):
                xi = row3(xf, i)
                vi = row3(vf, i)
                ki = k_warm[i]
                w = 0.0
                sx = 0.0
                sy = 0.0
                sz = 0.0
                sq = 0.0
                dv = 0.0
                ax = 0.0
                ay = 0.0
                az = 0.0
                own = cnt[i]
                for k in range(own + one[i]):
                    wij, gw, gx, gy, gz, g2, d, kk = _begin_pair(xf, vf, k_warm, xi, vi,
                                                                 np.intp(nbr[i, k]), ki, vol, h,
                                                                 kind, tiny2)
                    gw_pair[i, k] = gw
                    w += wij
                    sx += gx
                    sy += gy
                    sz += gz
                    sq += g2
                    dv += d
                    ax += kk * gx
                    ay += kk * gy
                    az += kk * gz
                    b[0, k] = wij
                    b[1, k] = gx
                    b[2, k] = gy
                    b[3, k] = gz
                    b[4, k] = g2
                    b[5, k] = d
                    b[6, k] = kk
                for k in range(own):  # j's share (the one-sided entries after them: i's only)
                    e = 9 * np.intp(nbr[i, k])
                    af[e] += b[0, k]
                    af[e + 1] -= b[1, k]
                    af[e + 2] -= b[2, k]
                    af[e + 3] -= b[3, k]
                    af[e + 4] += b[4, k]
                    af[e + 5] += b[5, k]
                    af[e + 6] -= b[6, k] * b[1, k]
                    af[e + 7] -= b[6, k] * b[2, k]
                    af[e + 8] -= b[6, k] * b[3, k]
                e = 9 * i
                af[e] += w
                af[e + 1] += sx
                af[e + 2] += sy
                af[e + 3] += sz
                af[e + 4] += sq
                af[e + 5] += dv
                af[e + 6] += ax
                af[e + 7] += ay
                af[e + 8] += az
            for i in range(rows[q], rows[q + 1]):
                e = 9 * i
                _begin_finish(i, w0 + af[e], af[e + 1], af[e + 2], af[e + 3], af[e + 4], af[e + 5],
                              af[e + 6], af[e + 7], af[e + 8], k_warm[i], m, h, rho0,
                              wall_d, wall_n, phi, dphi, wk, dt, rho, alpha, div, dv_warm,
                              grad_c)
                for c in range(9):
                    af[e + c] = 0.0

    return dfsph_begin, dfsph_begin_half


# KERNEL_CONSTANT: the first pass is the step's one pair pass that evaluates the kernel, and
# with the kernel's choice a runtime argument the vectorised pair loop computed both kernels and
# selected one. Compiled with the kernel's choice a constant: the peer dam break's first
# pass at t = 0.35 s 13.6 -> 12.5 ms (best of 41, alternating in one process), the same sums to
# round-off. (``numba.literally`` gave the same code but a 14 ms dispatch at every call; a
# kernel function passed as an argument is not cached.) Module attributes, so that
# ``first_pass`` reads them at each call (``benchmarks/peer_kernels.py`` wraps them).
# dfsph takes the cubic spline only (``params`` DFSPH_SUPPORT: with Wendland its solves run away).
dfsph_begin_cubic, dfsph_begin_half_cubic = _first_passes(KERNEL_CUBIC)


def first_pass(kind: int, half: bool):
    """The first pass (``dfsph_begin``, or ``dfsph_begin_half`` for half lists) compiled for
    kernel ``kind``, the cubic spline (the one dfsph takes); called as ``dfsph_begin(x, v,
    nbr, cnt, m, vol, h, rho0, ...)``, without the kind."""
    if kind != KERNEL_CUBIC:
        raise ValueError(f"dfsph's first pass is compiled for the cubic spline only (kernel "
                         f"{KERNEL_CUBIC}), got kernel {kind}")
    return dfsph_begin_half_cubic if half else dfsph_begin_cubic


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_stiffness_half(x, v, nbr, cnt, one, rows, gw_pair, h, rho_n, alpha, wall_d, wall_n,
                         wall_v, dphi, dt, density_mode, acc, k_out):
    """``dfsph_stiffness`` over half lists (``acc`` (n, 1)); returns the mean error."""
    n = x.shape[0]
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    af = acc.reshape(-1)
    total = 0.0
    for q in prange(rows.shape[0] - 1):
        for i in range(rows[q], rows[q + 1]):
            xi = row3(xf, i)
            vi = row3(vf, i)
            div = 0.0
            own = cnt[i]
            for k in range(own):  # LOOP_SPLIT
                j = np.intp(nbr[i, k])
                d = _div_pair(xf, vf, gw_pair, xi, vi, i, j, k)
                div += d
                af[j] += d
            for k in range(own, own + one[i]):
                div += _div_pair(xf, vf, gw_pair, xi, vi, i, np.intp(nbr[i, k]), k)
            af[i] += div
        part = 0.0
        for i in range(rows[q], rows[q + 1]):
            div = af[i] + _wall_divergence(v, wall_d, wall_n, wall_v, dphi, h, i)
            af[i] = 0.0
            err, kk = _error_stiffness(div, rho_n[i], alpha[i], dt, density_mode)
            k_out[i] = kk
            part += err
        total += part
    return total / max(n, 1)


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_apply_half(x, v, nbr, cnt, one, rows, gw_pair, h, k_in, wall_d, wall_n, dphi, wk, dt,
                     acc):
    """``dfsph_apply`` over half lists (``acc`` (n, 3)); updates v (a pass reads the
    neighbours' k and x only, so a run may update its particles before another is done)."""
    xf = x.reshape(-1)
    af = acc.reshape(-1)
    for q in prange(rows.shape[0] - 1):
        for i in range(rows[q], rows[q + 1]):
            xi = row3(xf, i)
            ki = k_in[i]
            ax = 0.0
            ay = 0.0
            az = 0.0
            own = cnt[i]
            for k in range(own + one[i]):
                j = np.intp(nbr[i, k])
                fx, fy, fz = _apply_pair(xf, k_in, gw_pair, xi, i, j, k, ki)
                ax += fx
                ay += fy
                az += fz
                if k < own:
                    af[3 * j] -= fx
                    af[3 * j + 1] -= fy
                    af[3 * j + 2] -= fz
            af[3 * i] += ax
            af[3 * i + 1] += ay
            af[3 * i + 2] += az
        for i in range(rows[q], rows[q + 1]):
            e = 3 * i
            _apply_finish(v, i, af[e], af[e + 1], af[e + 2], k_in[i], h, wall_d, wall_n, dphi,
                          wk, dt)
            af[e] = 0.0
            af[e + 1] = 0.0
            af[e + 2] = 0.0


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_forces_half(x, v, rho, nbr, cnt, one, rows, gw_pair, inv_vol, av, lam, eta2, g, acc,
                      a, div):
    """``dfsph_forces`` over half lists (``acc`` (n, 4)). Writes a, div."""
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    af = acc.reshape(-1)
    for q in prange(rows.shape[0] - 1):
        for i in range(rows[q], rows[q + 1]):
            xi = row3(xf, i)
            vi = row3(vf, i)
            ri = rho[i]
            ax = 0.0
            ay = 0.0
            az = 0.0
            dv = 0.0
            own = cnt[i]
            for k in range(own + one[i]):
                j = np.intp(nbr[i, k])
                fx, fy, fz, d = _force_pair(xf, vf, rho, gw_pair, xi, vi, i, j, k, ri, inv_vol,
                                            av, lam, eta2)
                ax += fx
                ay += fy
                az += fz
                dv += d
                if k < own:
                    af[4 * j] -= fx
                    af[4 * j + 1] -= fy
                    af[4 * j + 2] -= fz
                    af[4 * j + 3] += d
            af[4 * i] += ax
            af[4 * i + 1] += ay
            af[4 * i + 2] += az
            af[4 * i + 3] += dv
        for i in range(rows[q], rows[q + 1]):
            e = 4 * i
            a[i, 0] = af[e] + g[0]
            a[i, 1] = af[e + 1] + g[1]
            a[i, 2] = af[e + 2] + g[2]
            div[i] = af[e + 3]
            for c in range(4):
                af[e + c] = 0.0


# The per-particle bookkeeping of a step in parallel passes (they were 16 single-threaded
# NumPy passes, 2.1 ms of the peer's step); no fastmath, so each gives NumPy's bits.
@njit(parallel=True, cache=True)
def warm_stiffness(rho, p, share, rho0, k_warm, k_acc):
    """The warm start's stiffness from the last step's output pressure,
    ``k = share rho0 p / max(rho^2, 1e-12)`` (the inverse of ``pressure_output``), into
    ``k_warm``; ``k_acc`` zeroed."""
    for i in prange(rho.shape[0]):
        k_warm[i] = p[i] / max(rho[i] * rho[i], 1e-12) * (share * rho0) if share else 0.0
        k_acc[i] = 0.0


@njit(parallel=True, cache=True)
def normalised(rho, rho0, rho_n):
    """rho~ = rho / rho0."""
    for i in prange(rho.shape[0]):
        rho_n[i] = rho[i] / rho0


@njit(parallel=True, cache=True)
def accumulate(total, k):
    """total += k."""
    for i in prange(k.shape[0]):
        total[i] += k[i]


@njit(parallel=True, cache=True)
def hand_over(k_acc, warm, k_div):
    """After the divergence solve: ``k_div = k_acc`` (what it applied), ``k_acc = warm``
    (the density solve's count starts from the warm start's share)."""
    for i in prange(k_acc.shape[0]):
        k_div[i] = k_acc[i]
        k_acc[i] = warm[i]


@njit(parallel=True, cache=True)
def pressure_output(rho, k_acc, k_div, rho0, p, p_wall):
    """The pressure the solves applied: ``p = k_acc rho^2 / rho0`` (the density solve's, the
    output) and ``p_wall = (k_div + k_acc) rho^2 / rho0`` (both, the walls' reaction)."""
    for i in prange(rho.shape[0]):
        r2 = rho[i] * rho[i] / rho0
        p[i] = k_acc[i] * r2
        p_wall[i] = (k_div[i] + k_acc[i]) * r2


@njit(parallel=True, cache=True, fastmath=True)
def kick(v, a, dv, dt):
    """v += dt a + dv (flattened, FLAT_ROWS: one vectorised loop; 0.20 -> 0.12 ms at 117,649
    particles, medians of 101 alternating)."""
    vf = v.reshape(-1)
    af = a.reshape(-1)
    df = dv.reshape(-1)
    for i in prange(vf.shape[0]):
        vf[i] += dt * af[i] + df[i]


@njit(parallel=True, cache=True, fastmath=True)
def drift(x, v, dt):
    """x += dt v (flattened as ``kick``: 0.17 -> 0.08 ms)."""
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    for i in prange(xf.shape[0]):
        xf[i] += dt * vf[i]


class DFSPHSolver:
    """Implicit pressure: divergence and density solves (Bender & Koschier 2015)."""

    sound = 0.0  # no acoustic CFL bound: the step is limited by v_max and the force bound
    integrates = False  # its own kick and drift (symplectic Euler), not ``FluidSolver.integrate``

    def __init__(self, params):
        # ``fluid.cfl`` is the Courant number in particle diameters, SPlisHSPlasH's convention:
        # dt <= cfl 2r / v_max (integrate.stable_dt's displacement bound, in radii)
        self.max_displacement = 2.0 * (params.cfl or 0.4)

        self.params = params
        self.iterations_density = 0
        self.iterations_divergence = 0
        self.last_density_error = 0.0
        self.k_acc = None
        self.gw_pair = np.zeros((0, 0), PAIR_CACHE)

    def _buffers(self, f):
        n = f.state.n
        if self.k_acc is None or self.k_acc.shape[0] != n:
            self.alpha = np.zeros(n)
            self.k = np.zeros(n)
            self.k_acc = np.zeros(n)
            self.rho_n = np.zeros(n)
            self.zero_p = np.zeros(n)
            self.k_div = np.zeros(n)
            self.p_wall = np.zeros(n)  # pressure of both solves: the walls' reaction
            self.k_warm = np.zeros(n)
            self.div = np.zeros(n)
            self.dv_warm = np.zeros((n, 3))
            self.grad_c = np.zeros((n, 3))  # grad of rho / rho0 at x_t (``shifting``)
        nbr = f.grid.hnbr if f.grid.half else f.grid.nbr
        if self.gw_pair.shape != nbr.shape:  # the lists' width can grow
            self.gw_pair = np.zeros(nbr.shape, PAIR_CACHE)
        return self

    def _apply(self, f, dt):
        """Apply the stiffness ``k`` to the velocities; count it in ``k_acc``."""
        P, s, G = self.params, f.state, f.grid
        if G.half:
            dfsph_apply_half(s.x, s.v, G.hnbr, G.hcnt, G.hone, G.rows, self.gw_pair, P.h, self.k,
                             f.walls.ds, f.walls.g, f.dphi, f.wall_weight, dt, G.scatter(3))
        else:
            dfsph_apply(s.x, s.v, G.nbr, G.cnt, self.gw_pair, P.h, self.k, f.walls.ds,
                        f.walls.g, f.dphi, f.wall_weight, dt, G.per)
        accumulate(self.k_acc, self.k)  # what was applied (the last, unapplied k is not counted)

    def _stiffness(self, f, dt, density_mode: bool) -> float:
        """One pass over the pairs: the divergence on the current v, ``k``; the mean error."""
        P, s, G = self.params, f.state, f.grid
        if G.half:
            return dfsph_stiffness_half(s.x, s.v, G.hnbr, G.hcnt, G.hone, G.rows, self.gw_pair, P.h,
                                        self.rho_n, self.alpha, f.walls.ds, f.walls.g, f.walls.v,
                                        f.dphi, dt, density_mode, G.scatter(1), self.k)
        return dfsph_stiffness(s.x, s.v, G.nbr, G.cnt, self.gw_pair, P.h, self.rho_n,
                               self.alpha, f.walls.ds, f.walls.g, f.walls.v, f.dphi, dt,
                               density_mode, G.per, self.k)

    def _forces(self, f):
        """Non-pressure accelerations into ``state.a``; the pairs' divergence (times the
        particle volume) into ``f.div``. From the pair cache (``dfsph_forces``), or, with
        surface tension or Kelager's or Morris's viscosity, the WCSPH force pass with p = 0."""
        P, s, G = self.params, f.state, f.grid
        vol = s.mass / P.rest_density
        kind, visc = KERNEL_NAMES[P.kernel], VISC_MODEL[P.viscosity_model]
        pass_visc = P.viscosity_model in ("kelager", "morris")  # their own pair terms
        if G.half and pass_visc:  # (half lists: no surface tension)
            force_pass(kind, visc, True)(s.x, s.v, s.rho, self.zero_p, G.hnbr, G.hcnt, G.hone,
                                         G.rows, s.mass, P.h, P.alpha, P.c0,
                                         P.viscosity / P.rest_density, f.g, P.rest_density,
                                         f.walls.ds, f.walls.g, f.dphi, G.scatter(4), s.a, f.div)
            f.div *= vol
        elif P.surface_tension > 0.0 or pass_visc:
            force_pass(kind, visc, False)(s.x, s.v, s.rho, self.zero_p, G.nbr, G.cnt, s.mass,
                                          P.h, P.alpha, P.c0, P.viscosity / P.rest_density,
                                          P.surface_tension, P.surface_threshold, f.g,
                                          P.rest_density, f.walls.ds, f.walls.g, f.dphi, G.per,
                                          s.a, f.div)
            f.div *= vol
        else:
            av, lam, eta2 = viscosity_coefficients(visc, s.mass, P.h, P.alpha, P.c0,
                                                   P.viscosity / P.rest_density)
            if G.half:
                dfsph_forces_half(s.x, s.v, s.rho, G.hnbr, G.hcnt, G.hone, G.rows, self.gw_pair,
                                  1.0 / vol, av, lam, eta2, f.g, G.scatter(4), s.a, f.div)
            else:
                dfsph_forces(s.x, s.v, s.rho, G.nbr, G.cnt, self.gw_pair, 1.0 / vol, av, lam,
                             eta2, f.g, G.per, s.a, f.div)
        f.wall_hydrostatic(s.a)
        f.wall_viscosity(s.a)

    def _divergence_solve(self, f, dt, err: float) -> tuple[int, bool]:
        """Iterate the divergence solve from the stiffness ``k`` and error ``err`` of the
        step's first pass: at least MIN_DIVERGENCE_ITERATIONS, then until ``err`` meets the
        tolerance. The check after the first iteration is the force pass's divergence (the
        forces are then done); later checks are stiffness passes. Returns (iterations,
        whether ``state.a`` holds the forces at the final velocities)."""
        P, s, t = self.params, f.state, f.timer
        tol = P.divergence_tolerance / dt
        it = 0
        fresh = False
        while not ((err <= tol and it >= MIN_DIVERGENCE_ITERATIONS)
                   or it >= P.max_iterations):
            with t("pressure"):
                self._apply(f, dt)
            it += 1
            if it == 1:
                with t("forces"):
                    self._forces(f)
                with t("pressure"):
                    err = dfsph_stiffness_from(s.v, f.div, 1.0, self.rho_n, self.alpha,
                                               f.walls.ds, f.walls.g, f.walls.v, f.dphi, P.h,
                                               dt, False, self.k)
                fresh = True
            else:
                with t("pressure"):
                    err = self._stiffness(f, dt, False)
                fresh = False
        return it, fresh

    def _density_solve(self, f, dt) -> int:
        """Iterate the density solve on v* (at least ``fluid.min_density_iterations``, two as
        SPlisHSPlasH). When the check before the last iteration of the minimum already meets
        the tolerance, that iteration (done for the minimum only) ends the solve without a
        check of its own: one pass over the pairs less per step (peer dam break: 2.07
        iterations per step either way, mean density error 0.017% either way)."""
        P = self.params
        least = P.min_density_iterations
        it = 0
        while True:
            err = self._stiffness(f, dt, True)
            self.last_density_error = err
            if (err <= P.density_tolerance and it >= least) or it >= P.max_iterations:
                return it
            self._apply(f, dt)
            it += 1
            if it == least and err <= P.density_tolerance:
                return it

    def advance(self, f, dt: float):
        P, s, t = self.params, f.state, f.timer
        self._buffers(f)
        kind = KERNEL_NAMES[P.kernel]
        vol = s.mass / P.rest_density
        warm = self.k_warm  # in place, no allocation in the step
        # last step's density-solve stiffness, from the state's p and rho (reordered and
        # checkpointed with the particles): k = p rho0 / rho^2, the inverse of the output
        warm_stiffness(s.rho, s.p, warm_share(P.warm_start) if s.steps > 0 else 0.0,
                       P.rest_density, warm, self.k_acc)
        with t("density"):
            G = f.grid
            begin = first_pass(kind, G.half)
            if G.half:
                begin(s.x, s.v, G.hnbr, G.hcnt, G.hone, G.rows, s.mass, vol, P.h, P.rest_density,
                      f.walls.ds, f.walls.g, f.phi, f.dphi, f.wall_weight, warm, dt,
                      G.scatter(9), s.rho,
                      self.alpha, self.div, self.dv_warm, self.gw_pair, self.grad_c)
            else:
                begin(s.x, s.v, G.nbr, G.cnt, s.mass, vol, P.h, P.rest_density, f.walls.ds,
                      f.walls.g, f.phi, f.dphi, f.wall_weight, warm, dt, G.per, s.rho,
                      self.alpha, self.div, self.dv_warm, self.gw_pair, self.grad_c)
            normalised(s.rho, P.rest_density, self.rho_n)
        with t("pressure"):
            err = dfsph_stiffness_from(s.v, self.div, 1.0, self.rho_n, self.alpha, f.walls.ds,
                                       f.walls.g, f.walls.v, f.dphi, P.h, dt, False, self.k)
        self.iterations_divergence, fresh = self._divergence_solve(f, dt, err)
        if not fresh:
            with t("forces"):
                self._forces(f)
        with t("integration"):
            kick(s.v, s.a, self.dv_warm, dt)  # v* = v + dt a, and the warm start's share
        # the walls' reaction counts both solves; the output pressure is the density solve's
        hand_over(self.k_acc, warm, self.k_div)
        with t("pressure"):
            self.iterations_density = self._density_solve(f, dt)
        with t("integration"):
            drift(s.x, s.v, dt)
            if P.shifting > 0.0:  # down the concentration's gradient (``shifting``)
                shift(s.x, self.grad_c, self.rho_n, shift_coefficient(P.shifting, P.h, s.v, dt),
                      MAX_SHIFT * P.h, C_FREE, C_BULK)
        # the pressure the solves applied, for output and the walls' reaction:
        # k = p rho0 / rho^2 for the symmetric form, so p ~ k_acc rho^2 / rho0 (per step)
        pressure_output(s.rho, self.k_acc, self.k_div, P.rest_density, s.p, self.p_wall)
