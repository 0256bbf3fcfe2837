"""Divergence-free SPH (Bender & Koschier 2015, "Divergence-free smoothed particle hydrodynamics",
SCA; and Bender & Koschier 2017 TVCG), with walls from the distance map (Bender et al. 2019).

In normalised density ``rho~ = rho / rho0`` and particle volume ``V = m / rho0``, a pressure
"stiffness" ``k_i`` (m^2/s^2) gives the symmetric acceleration::

    a_i = - sum_j V (k_i + k_j) grad W_ij  -  2 k_i grad Phi_i,    grad Phi = Phi'(ds) g (walls)

The wall mirrors the particle's own stiffness (``k_b = k_i``, the pressure mirroring of the WCSPH
walls): a uniform pressure then exerts no net force next to a wall. With a one-sided wall term
(``k_i grad Phi``) the solve needs twice the pressure at walls (measured: bottom pressure 1.75 x
rho0 g H in the hydrostatic tank). Assuming only ``k_i`` acts (the method's Jacobi-like step), the
density change it causes is ``-dt^2 k_i D_i`` with, for ``S = sum_j V grad W_ij``,
``G = grad Phi_i``, ``D_i = (S + 2G).(S + G) + sum_j |V grad W_ij|^2``; with ``alpha_i = 1/D_i``:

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
applies the previous step's stiffness, so in slowly changing flow it starts near the answer.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .density import summation_density
from .forces import VISC_MODEL, wcsph_forces
from .kernels import KERNEL_NAMES, accurate_dwdr, table_lookup


# The warm start applies this share of the last step's stiffness: measured on the peer dam
# break at 0.04 m, 1.0 overshoots (jets at 14 m/s against 8, 1.5x the steps), 0.8 halves the
# density iterations (6.0 -> 2.2) at the same step count, 0.5 saves less (4.4).
WARM_START = 0.8

# PAIR_LOOPS: the pair loops below carry no branch (the self pair's r = 0 gives zero through
# ``r + tiny`` and ``r_vec = 0``), so they vectorise as the WCSPH force loop does.


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_alpha(x, nbr, cnt, vol, h, kind, wall_d, wall_n, dphi, alpha):
    n_walls = wall_d.shape[0]
    tiny = 1e-9 * h  # r + tiny: the self pair (r = 0) adds nothing, and no branch (PAIR_LOOPS)
    for i in prange(x.shape[0]):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        sq = 0.0
        for k in range(cnt[i]):
            j = nbr[i, k]
            rx = x[i, 0] - x[j, 0]
            ry = x[i, 1] - x[j, 1]
            rz = x[i, 2] - x[j, 2]
            r = math.sqrt(rx * rx + ry * ry + rz * rz)
            gw = vol * accurate_dwdr(kind, r, h) / (r + tiny)
            gx = gw * rx
            gy = gw * ry
            gz = gw * rz
            sx += gx
            sy += gy
            sz += gz
            sq += gx * gx + gy * gy + gz * gz
        gx = 0.0
        gy = 0.0
        gz = 0.0
        for c in range(n_walls):
            d = wall_d[c, i]
            if d < h:
                s = table_lookup(dphi, d, h)
                gx += s * wall_n[c, i, 0]
                gy += s * wall_n[c, i, 1]
                gz += s * wall_n[c, i, 2]
        # mirrored walls (k_b = k_i): D = (S + 2G).(S + G) + sum |V grad W|^2
        den = (sx + 2.0 * gx) * (sx + gx) + (sy + 2.0 * gy) * (sy + gy) \
            + (sz + 2.0 * gz) * (sz + gz) + sq
        alpha[i] = 1.0 / den if den > 1e-9 else 0.0


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_stiffness(x, v, nbr, cnt, vol, h, kind, rho_n, alpha, wall_d, wall_n, wall_v, dphi,
                    dt, density_mode, k_out):
    """Predicted error per particle -> stiffness ``k``; returns the mean error.

    density_mode: err = rho~ + dt div - 1 (clamped >= 0), k = err alpha / dt^2;
    else:         err = div (clamped >= 0),          k = err alpha / dt.
    """
    n = x.shape[0]
    n_walls = wall_d.shape[0]
    tiny = 1e-9 * h
    total = 0.0
    for i in prange(n):
        div = 0.0
        for k in range(cnt[i]):
            j = nbr[i, k]
            rx = x[i, 0] - x[j, 0]
            ry = x[i, 1] - x[j, 1]
            rz = x[i, 2] - x[j, 2]
            r = math.sqrt(rx * rx + ry * ry + rz * rz)
            gw = vol * accurate_dwdr(kind, r, h) / (r + tiny)
            div += gw * ((v[i, 0] - v[j, 0]) * rx + (v[i, 1] - v[j, 1]) * ry
                         + (v[i, 2] - v[j, 2]) * rz)
        for c in range(n_walls):
            d = wall_d[c, i]
            if d < h:
                s = table_lookup(dphi, d, h)
                div += s * ((v[i, 0] - wall_v[c, i, 0]) * wall_n[c, i, 0]
                            + (v[i, 1] - wall_v[c, i, 1]) * wall_n[c, i, 1]
                            + (v[i, 2] - wall_v[c, i, 2]) * wall_n[c, i, 2])
        if density_mode:
            err = max(rho_n[i] + dt * div - 1.0, 0.0)
            kk = err * alpha[i] / (dt * dt)
        else:
            err = max(div, 0.0)
            kk = err * alpha[i] / dt
        k_out[i] = kk
        total += err
    return total / max(n, 1)


@njit(parallel=True, cache=True, fastmath=True)
def dfsph_apply(x, v, nbr, cnt, vol, h, kind, k_in, wall_d, wall_n, dphi, dt):
    """v_i -= dt [sum_j V (k_i + k_j) grad W_ij + 2 k_i grad Phi_i]."""
    n_walls = wall_d.shape[0]
    tiny = 1e-9 * h
    for i in prange(x.shape[0]):
        ki = k_in[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(cnt[i]):
            j = nbr[i, k]
            rx = x[i, 0] - x[j, 0]
            ry = x[i, 1] - x[j, 1]
            rz = x[i, 2] - x[j, 2]
            r = math.sqrt(rx * rx + ry * ry + rz * rz)
            gw = (ki + k_in[j]) * vol * accurate_dwdr(kind, r, h) / (r + tiny)
            ax += gw * rx
            ay += gw * ry
            az += gw * rz
        if ki != 0.0:
            for c in range(n_walls):
                d = wall_d[c, i]
                if d < h:
                    s = 2.0 * ki * table_lookup(dphi, d, h)
                    ax += s * wall_n[c, i, 0]
                    ay += s * wall_n[c, i, 1]
                    az += s * wall_n[c, i, 2]
        # v_i is read by neighbours in this pass only through k (not v), so in-place is safe
        v[i, 0] -= dt * ax
        v[i, 1] -= dt * ay
        v[i, 2] -= dt * az


@njit(parallel=True, cache=True, fastmath=True)
def kick_drift(x, v, a, dt, kick, drift):
    for i in prange(x.shape[0]):
        for d in range(3):
            if kick:
                v[i, d] += dt * a[i, d]
            if drift:
                x[i, d] += dt * v[i, d]


class DFSPHSolver:
    """Implicit pressure: divergence and density solves (Bender & Koschier 2015)."""

    sound = 0.0  # no acoustic CFL bound: the step is limited by v_max and the force bound

    def __init__(self, params):
        # ``fluid.cfl`` is the Courant number in particle diameters, SPlisHSPlasH's convention:
        # dt <= cfl 2r / v_max (integrate.stable_dt's displacement bound, in radii)
        self.max_displacement = 2.0 * (params.cfl or 0.4)

        self.params = params
        self.iterations_density = 0
        self.iterations_divergence = 0
        self.last_density_error = 0.0
        self.k_acc = None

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
        return self

    def _solve(self, f, dt, density_mode: bool, tol: float, warm=None) -> int:
        """Iterate one solve; ``warm`` (stiffness per particle) is applied first and counted."""
        P, s = self.params, f.state
        vol = s.mass / P.rest_density
        kind = KERNEL_NAMES[P.kernel]
        if warm is not None:
            dfsph_apply(s.x, s.v, f.grid.nbr, f.grid.cnt, vol, P.h, kind, warm, f.walls.ds,
                        f.walls.g, f.dphi, dt)
            self.k_acc += warm
        it = 0
        while True:
            err = dfsph_stiffness(s.x, s.v, f.grid.nbr, f.grid.cnt, vol, P.h, kind, self.rho_n,
                                  self.alpha, f.walls.ds, f.walls.g, f.walls.v, f.dphi, dt,
                                  density_mode, self.k)
            if density_mode:
                self.last_density_error = err
            done = err <= tol and it >= (2 if density_mode else 1)
            if done or it >= P.max_iterations:
                return it
            dfsph_apply(s.x, s.v, f.grid.nbr, f.grid.cnt, vol, P.h, kind, self.k, f.walls.ds,
                        f.walls.g, f.dphi, dt)
            self.k_acc += self.k  # what was applied (the last, unapplied k is not counted)
            it += 1

    def advance(self, f, dt: float):
        P, s, t = self.params, f.state, f.timer
        self._buffers(f)
        self.k_acc[:] = 0.0
        kind = KERNEL_NAMES[P.kernel]
        vol = s.mass / P.rest_density
        warm = None
        if P.warm_start and s.steps > 0:
            # last step's density-solve stiffness, from the state's p and rho (reordered and
            # checkpointed with the particles): k = p rho0 / rho^2, the inverse of the output
            warm = self.k_warm  # in place, no allocation in the step
            np.multiply(s.rho, s.rho, out=warm)
            np.maximum(warm, 1e-12, out=warm)
            np.divide(s.p, warm, out=warm)
            warm *= WARM_START * P.rest_density
        with t("density"):
            summation_density(s.x, f.grid.nbr, f.grid.cnt, s.mass, P.h, f.dens_kind,
                              P.rest_density, f.walls.ds, f.phi, s.rho)
            np.divide(s.rho, P.rest_density, out=self.rho_n)
            dfsph_alpha(s.x, f.grid.nbr, f.grid.cnt, vol, P.h, kind, f.walls.ds, f.walls.g,
                        f.dphi, self.alpha)
        with t("pressure"):
            self.iterations_divergence = self._solve(f, dt, False, P.divergence_tolerance / dt)
        with t("forces"):
            wcsph_forces(s.x, s.v, s.rho, self.zero_p, f.grid.nbr, f.grid.cnt, s.mass, P.h,
                         kind, VISC_MODEL[P.viscosity_model], P.alpha, P.c0,
                         P.viscosity / P.rest_density, P.surface_tension, P.surface_threshold,
                         f.g, P.rest_density, f.walls.ds, f.walls.g, f.dphi, s.a)
            f.wall_hydrostatic(s.a)
            f.wall_viscosity(s.a)
        with t("integration"):
            kick_drift(s.x, s.v, s.a, dt, True, False)
        self.k_div[:] = self.k_acc  # the walls' reaction counts both solves
        self.k_acc[:] = 0.0  # the output pressure is the density solve's (see below)
        with t("pressure"):
            self.iterations_density = self._solve(f, dt, True, P.density_tolerance, warm)
        with t("integration"):
            kick_drift(s.x, s.v, s.a, dt, False, True)
        # the pressure the solves applied, for output and the walls' reaction:
        # k = p rho0 / rho^2 for the symmetric form, so p ~ k_acc rho^2 / rho0 (per step)
        np.multiply(self.k_acc, s.rho * s.rho / P.rest_density, out=s.p)
        self.k_div += self.k_acc
        np.multiply(self.k_div, s.rho * s.rho / P.rest_density, out=self.p_wall)
