"""Time integration and the time-step bounds.

Symplectic (semi-implicit) Euler, report sec. 3.7::

    v_{t+1} = v_t + dt a_t          x_{t+1} = x_t + dt v_{t+1}

Leapfrog in kick-drift-kick form (velocity Verlet, Kelager 2006 sec. 4.1 / report sec. 3.7)::

    x_{t+1} = x_t + dt v_t + dt^2/2 a_t        v_{t+1} = v_t + dt/2 (a_t + a_{t+1})

``a_{t+1}`` is only known in the next step, so the step stores ``a_t`` and first completes the
previous velocity with ``dt_prev/2 (a_t - a_{t-1})`` (exact for constant ``a``: free fall is
reproduced to round-off).

Time-step bounds (Monaghan 1992; Becker & Teschner 2007), ``h`` the support radius::

    dt <= cfl h / (c + v_max)        acoustic CFL (c: speed of sound of the EOS)
    dt <= 0.25 sqrt(h / a_max)       force bound
    dt <= 0.125 (h/2)^2 / nu         viscous bound (nu = mu / rho0; Morris, Fox & Zhu 1997,
                                     eq. 31, for the smoothing length h/2): at 0.125 h^2 / nu
                                     a channel's no-slip walls (ghosts at 2 v_w - v_i) made the
                                     flow flip sign from step to step
    dt <= f r / v_max                displacement bound: no particle moves more than a fraction
                                     f of its radius, so none can cross a wall in one step
                                     (issue 3): contacts keep centres r from walls. f = 0.5 for
                                     the explicit solvers; 2 cfl for dfsph (``cfl`` particle
                                     diameters per step, SPlisHSPlasH's convention; 0.8 at the
                                     default 0.4)

Free particles (spray): a particle with no other particle and no wall within ``h`` interacts
with nothing this step, so the acoustic and displacement bounds read the largest speed of the
others (``split_speeds``), and each free particle faster than them may move its own
``free_allowance``: the bound particles' displacement plus half its clearance beyond ``h``
(nearest particle searched out to 2 h), at most ``h - r``. It then meets water or a wall no
deeper than a bound particle could. Measured on the peer dam break (125k particles, 1 s): one
droplet thrown at 10.4 m/s from a corner jet set the step from t = 0.25 to 0.7 s; without it
the run takes 740 steps instead of 877 (SPlisHSPlasH, whose step follows every particle,
takes 739 on its own flow).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, fastmath=True)
def euler_step(x, v, a, dv, dt):
    """Symplectic Euler over the (n, 3) arrays flattened (one vectorised loop, as
    ``dfsph.kick``)."""
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    af = a.reshape(-1)
    df = dv.reshape(-1)
    for i in prange(xf.shape[0]):
        vi = vf[i] + df[i] + dt * af[i]
        vf[i] = vi
        xf[i] += dt * vi


@njit(parallel=True, cache=True, fastmath=True)
def leapfrog_step(x, v, a, a_prev, dv, dt, dt_prev):
    """Kick-drift-kick Leapfrog (module doc) over the arrays flattened, as ``euler_step``."""
    xf = x.reshape(-1)
    vf = v.reshape(-1)
    af = a.reshape(-1)
    pf = a_prev.reshape(-1)
    df = dv.reshape(-1)
    for i in prange(xf.shape[0]):
        vi = vf[i] + 0.5 * dt_prev * (af[i] - pf[i]) + df[i]
        xf[i] += dt * vi + 0.5 * dt * dt * af[i]
        vf[i] = vi + dt * af[i]
        pf[i] = af[i]


@njit(parallel=True, cache=True, fastmath=True)
def max_norms(v, a):
    """(max |v|, max |a|) over the particles (reductions, no allocation in the step)."""
    vm = 0.0
    am = 0.0
    for i in prange(v.shape[0]):
        vm = max(vm, v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
        am = max(am, a[i, 0] ** 2 + a[i, 1] ** 2 + a[i, 2] ** 2)
    return math.sqrt(vm), math.sqrt(am)


@njit(parallel=True, cache=True)
def scan_state(x, v, rho, lo, hi):
    """One pass of the run's guard over the state: (particles outside [lo, hi], first particle
    with a non-finite position, velocity or density (-1: none), the largest |v|^2).

    Not fastmath: the finiteness tests must see NaN and inf."""
    n = x.shape[0]
    out = 0
    bad = n
    v2 = 0.0
    for i in prange(n):
        ok = math.isfinite(rho[i])
        outside = False
        s = 0.0
        for d in range(3):
            ok = ok and math.isfinite(x[i, d]) and math.isfinite(v[i, d])
            outside = outside or x[i, d] < lo[d] or x[i, d] > hi[d]
            s += v[i, d] * v[i, d]
        out += 1 if outside else 0
        bad = min(bad, n if ok else i)  # unconditional reductions: prange recognises them
        v2 = max(v2, s if ok else 0.0)
    return out, (bad if bad < n else -1), v2


def stable_dt(h: float, radius: float, sound: float, nu: float, v_max: float, a_max: float,
              cfl: float, displacement: float = 0.5, v_move: float | None = None) -> float:
    """The largest step every bound above allows (``cfl`` 0 means 0.4 for the acoustic bound).
    ``v_move``: the largest speed of the particles that interact (``split_speeds``), which the
    acoustic and displacement bounds read (default ``v_max``); the free particles, which
    interact with nothing this step, have their own bound (``free_allowance``)."""
    c = cfl or 0.4
    v_move = v_max if v_move is None else v_move
    dt = c * h / (sound + v_move) if sound + v_move > 0 else math.inf
    if a_max > 0:
        dt = min(dt, 0.25 * math.sqrt(h / a_max))
    if nu > 0:
        dt = min(dt, 0.125 * 0.25 * h * h / nu)
    if v_move > 0:
        dt = min(dt, displacement * radius / v_move)
    return dt


@njit(cache=True, inline="always")
def _is_free(i, cnt, wall_d, h):
    free = cnt[i] <= 1  # the list holds the particle itself
    for c in range(wall_d.shape[0]):
        free = free and wall_d[c, i] >= h
    return free


@njit(parallel=True, cache=True)
def split_speeds(v, cnt, wall_d, h):
    """(largest |v| of the bound particles, of the free ones): a free particle has no other
    particle and no wall within ``h`` (``cnt`` from the neighbour list, ``wall_d`` (C, N))."""
    vb = 0.0
    vf = 0.0
    for i in prange(v.shape[0]):
        s = v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2
        free = _is_free(i, cnt, wall_d, h)
        vb = max(vb, 0.0 if free else s)
        vf = max(vf, s if free else 0.0)
    return math.sqrt(vb), math.sqrt(vf)


@njit(cache=True)
def fast_free(v, cnt, wall_d, h, v_cut, out):
    """Indices of the free particles faster than ``v_cut`` into ``out``; returns their count."""
    k = 0
    v2 = v_cut * v_cut
    for i in range(v.shape[0]):
        if v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2 > v2 and _is_free(i, cnt, wall_d, h):
            out[k] = i
            k += 1
    return k


def free_allowance(clear: np.ndarray, h: float, radius: float, move: float) -> np.ndarray:
    """How far a free particle may move in one step, m, from its clearance ``clear`` (distance
    to the nearest other particle, >= h): ``move + (clear - h) / 2``, at most ``h - r``.

    The bound particles move at most ``move`` per step, so two of them that start just outside
    each other's support end at least ``h - 2 move`` apart. A free particle keeps that
    guarantee against any other particle ``j`` at distance ``D >= clear``: against a bound one,
    ``move + (clear - h) / 2 + move <= D - h + 2 move``; against a free one, half of the gap
    each. A wall is at least ``h`` away, so the cap ``h - r`` leaves it outside the contact
    distance (at most ``r``). At ``clear = h`` this is the bound particles' ``move``."""
    return np.minimum(move + 0.5 * (clear - h), max(move, h - radius))
