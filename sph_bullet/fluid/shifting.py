"""Particle shifting: positions nudged down the gradient of the particles' concentration, so
that a disordered arrangement relaxes towards a uniform one without moving the water.

Fick's law on the concentration ``C_i = rho_i / rho0`` (the normalised density with the walls'
share, whose gradient DFSPH's first pass sums anyway: ``grad C_i = sum_j V grad W_ij +
Phi'(d_i) grad d_i``), after the drift (Lind, Xenakis, Stansby & Rogers 2012, "Incompressible
smoothed particle hydrodynamics for free-surface flows: a generalised diffusion-based algorithm
for stability and validations for impulsive flows and propagating waves", J. Comput. Phys.
231; with the coefficient of Skillen, Lind, Stansby & Rogers 2013, CMAME 265)::

    dr_i = - D grad C_i,      D = min(A h U dt, D_MAX h^2)

with ``A = fluid.shifting``, ``h`` the kernel's support, ``U`` the fastest particle's speed of
the step and ``dt`` the step. The shift is an explicit diffusion of C, stable only for D below
about 0.05 h^2 (measured, water at rest with a fixed D: 0.04 h^2 held, 0.08 h^2 ran away), so
D is capped at ``D_MAX`` h^2, which a fast flow's step would otherwise exceed. A free surface
has a concentration gradient of its own (the missing neighbours), which shifting would read as
disorder and smear outwards: particles whose
concentration is below ``C_FREE`` are not shifted, and those between it and ``C_BULK`` by a
share that ramps from 0 to 1. The shift is capped at ``MAX_SHIFT`` h a step. Velocities are
left as they are (the shift is a re-sampling of the flow, a tenth of a per cent of h a step).
"""
from __future__ import annotations

import math

from numba import njit, prange

from .integrate import max_norms

C_FREE = 0.92   # below: a free-surface particle, not shifted
C_BULK = 0.98   # above: the bulk, shifted in full
MAX_SHIFT = 0.05  # of h, per step
D_MAX = 0.02  # of h^2: the explicit diffusion's stability (module doc)


@njit(cache=True, inline="always")
def surface_weight(c, c_free, c_bulk):
    """The share of its shift (or of the transport velocity's push, ``transport``) a particle
    of concentration ``c`` takes: 0 at or below ``c_free`` (a free surface's), ramping to 1 at
    ``c_bulk``."""
    if c <= c_free:
        return 0.0
    return min((c - c_free) / (c_bulk - c_free), 1.0)


def shift_coefficient(A: float, h: float, v, dt: float) -> float:
    """``D = min(A h U dt, D_MAX h^2)`` (m^2) with U the fastest of the velocities ``v``
    (``integrate.max_norms``, whose second norm is of ``v`` again here)."""
    return min(A * h * max_norms(v, v)[0] * dt, D_MAX * h * h)


@njit(parallel=True, cache=True, fastmath=True)
def shift(x, grad_c, c, D, cap, c_free, c_bulk):
    """``x_i -= w_i D grad_c_i`` (in place), with ``w_i`` the ramp of ``c_i`` from ``c_free``
    (0) to ``c_bulk`` (1) and the shift's length capped at ``cap`` (m)."""
    for i in prange(x.shape[0]):
        w = surface_weight(c[i], c_free, c_bulk)
        if w == 0.0:
            continue
        w *= D
        dx = -w * grad_c[i, 0]
        dy = -w * grad_c[i, 1]
        dz = -w * grad_c[i, 2]
        s = math.sqrt(dx * dx + dy * dy + dz * dz)
        if s > cap:
            f = cap / s
            dx *= f
            dy *= f
            dz *= f
        x[i, 0] += dx
        x[i, 1] += dy
        x[i, 2] += dz
