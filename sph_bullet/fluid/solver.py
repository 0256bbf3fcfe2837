"""The fluid core: one step of SPH over the state arrays (no PyBullet, no Rerun here).

``FluidSolver.step(dt)`` reads as the recipe of the report (sec. 3; Kelager 2006 alg. 1):

1. neighbours: hash every particle, counting-sort, reorder the arrays into table order, build
   the neighbour lists (``neighbors``: ``hashing``, ``cells``, ``kept_lists``);
2. the pressure solver's ``advance`` (``SeedSolver``, ``WCSPHSolver``, ``DFSPHSolver``):
   density (with self and walls), pressure, forces, XSPH, integration.

``plan`` (the step size) does step 1 first, as SPlisHSPlasH computes its CFL step after the
neighbour search: the bound reads which particles are free (no neighbour, no wall within h;
``integrate.free_allowance``), and ``step`` then reuses those lists.

Walls and contacts come from outside (the simulation asks the colliders first and hands the
answers in as ``WallData``); the solver reorders them with the particles.

A pressure solver is a class with ``advance(fluid, dt)`` and ``sound`` (speed of sound for the
CFL bound); a new one slots in by adding it to ``SOLVERS``.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from .continuity import FLOOR as DENSITY_FLOOR
from .continuity import continuity_rate, continuity_rate_half, density_step
from .density import (DENSITY_KERNEL, compression, density_from_sums, linear_eos,
                      summation_density, summation_density_half, tait_eos)
from .forces import VISC_MODEL, force_pass, seed_forces, wall_hydrostatic, wall_viscosity
from .integrate import (euler_step, fast_free, free_allowance, leapfrog_step, max_norms,
                        split_speeds, stable_dt)
from .kernels import (KERNEL_NAMES, wall_moment_table, wall_tables,
                      wall_friction_table, wall_tangential_viscosity_table,
                      wall_viscosity_table)
from .kept_lists import max_moved2
from .neighbors import HashGrid
from .reorder import gather, gather_rows, permute, permute_rows
from .params import FluidParams
from .periodic import period, wrap
from .state import FluidState
from .timers import PhaseTimer
from .shifting import C_FREE
from .transport import transport_drift, transport_forces
from .walls import WallData


class SeedSolver:
    """The report's method: poly6 density, linear EOS, Kelager forces, XSPH."""

    max_displacement = 0.5  # radii per step (integrate.stable_dt)

    def __init__(self, params: FluidParams):
        self.sound = params.sound

    def advance(self, f: "FluidSolver", dt: float):
        P, s, t = f.params, f.state, f.timer
        with t("density"):
            f.density()
        with t("pressure"):
            linear_eos(s.rho, P.rest_density, P.gas_constant, s.p)
        with t("forces"):
            seed_forces(s.x, s.v, s.rho, s.p, f.grid.nbr, f.grid.cnt, s.mass, P.h, P.viscosity,
                        P.surface_tension, P.surface_threshold, P.xsph, f.g, P.rest_density,
                        f.walls.ds, f.walls.g, f.dphi, f.grid.per, s.a, f.dv)
        f.integrate(dt)


class WCSPHSolver:
    """Weakly compressible SPH with the Tait equation of state."""

    max_displacement = 0.5

    def __init__(self, params: FluidParams):
        self.sound = params.c0

    def advance(self, f: "FluidSolver", dt: float):
        P, s, t, G = f.params, f.state, f.timer, f.grid
        with t("density"):
            if P.density != "continuity":  # else rho is the state (advanced below)
                f.density()
        with t("pressure"):
            tait_eos(s.rho, P.rest_density, P.stiffness, P.gamma, P.clamp_negative_pressure, s.p)
        with t("forces"):
            forces = force_pass(KERNEL_NAMES[P.kernel], VISC_MODEL[P.viscosity_model], G.half)
            if G.half:
                forces(s.x, s.v, s.rho, s.p, G.hnbr, G.hcnt, G.hone, G.rows, s.mass, P.h, P.alpha,
                       P.c0, P.viscosity / P.rest_density, f.g, P.rest_density, f.walls.ds,
                       f.walls.g, f.dphi_p, G.scatter(4), s.a, f.div)
            else:
                forces(s.x, s.v, s.rho, s.p, G.nbr, G.cnt, s.mass, P.h, P.alpha, P.c0,
                       P.viscosity / P.rest_density, P.surface_tension, P.surface_threshold, f.g,
                       P.rest_density, f.walls.ds, f.walls.g, f.dphi_p, G.per, s.a, f.div)
            f.wall_hydrostatic(s.a)
            f.wall_viscosity(s.a)
            f.transport_forces(s.a)
        f.integrate(dt)
        f.transport_drift(dt)
        if P.density == "continuity":
            # the rate at the new positions and velocities: rho^{n+1} = rho^n + dt D(x^{n+1},
            # v^{n+1}), the symplectic Euler of the pair (v, rho); the rate at the step's start
            # (forward Euler) amplified the lattice's acoustic modes (omega dt ~ 1 there)
            with t("density"):
                f.density_rate()
                density_step(s.rho, f.drho, dt, DENSITY_FLOOR * P.rest_density
                             if P.clamp_negative_pressure else -math.inf)


def _dfsph():
    from .dfsph import DFSPHSolver
    return DFSPHSolver


# EQUAL_STEPS: within this many steps of a frame (or the end), the time left is split into
# equal steps; farther off, the step is the bound itself, so a long run takes the same steps
# as without a frame (the sweep's floating box drifts 6.7 mm in 2 s as before this rule; a
# split over the whole run moves every step by up to dt / (time left), and the drift, a
# chaotic figure that such changes spread over 5.5-16.5 mm, with it: 16.5 mm).
EQUAL_STEPS = 8


def _no_sliver(step: float, remaining: float) -> float:
    """The step towards ``remaining`` seconds: ``step``, or, within EQUAL_STEPS steps of it,
    ``remaining`` split into the fewest equal steps of at most ``step``, ``remaining /
    ceil(remaining / step)`` (a hair over a whole number of steps, float round-off, counts as
    that number). So the steps up to a frame are alike and none is short (at least 7/8 of the
    bound where the bound holds still): DFSPH's density solve corrects the error left by the
    last step with a velocity of about err / dt, so a short step ahead of a frame kicked the
    water (a still tank at a 0.1% tolerance: 23 -> 31 mm/s rms over a last step of half the
    size, which round-off in ``remaining`` had cut in two), and a 1e-9 s one put a particle at
    3e11 m/s."""
    if not math.isfinite(remaining):
        return step
    n = max(1, math.ceil(remaining / step * (1.0 - 1e-9)))
    return remaining / n if n <= EQUAL_STEPS else step


SOLVERS = {"seed": lambda: SeedSolver, "wcsph": lambda: WCSPHSolver, "dfsph": _dfsph}


class FluidSolver:
    """SPH over a ``FluidState`` with constant ``FluidParams``.

    gravity  (3,) m/s^2
    walls    ``WallData`` for the colliders (None: no walls, the fluid is free)
    timer    per-phase ``PhaseTimer``, read after a run
    domain   (min (3,), max (3,)) m, with ``periodic`` (3 bools): the axes on which the domain
             wraps (``periodic`` module: positions kept in [min, max), pairs at their nearest
             image, full neighbour lists); open on every axis by default
    """

    def __init__(self, params: FluidParams, state: FluidState, gravity=(0.0, 0.0, -9.81),
                 walls: WallData | None = None, timer: PhaseTimer | None = None,
                 domain=None, periodic=(False, False, False)):
        self.params = params
        self.state = state
        # the passes index the (n, 3) arrays flattened (``dfsph`` FLAT_ROWS): a state made by
        # hand with other layouts or dtypes gets float64 C-contiguous copies (the documented form)
        for name in ("x", "v", "a", "rho", "p"):
            arr = getattr(state, name)
            if arr.dtype != np.float64 or not arr.flags.c_contiguous:
                setattr(state, name, np.ascontiguousarray(arr, dtype=np.float64))
        self.g = np.asarray(gravity, dtype=np.float64).copy()
        self.walls = walls if walls is not None else WallData(0, state.n)
        self.timer = timer or PhaseTimer()
        # the lists reach (1 + neighbor_skin) h and are kept while every particle stays within
        # half the skin of where they were built (``neighbors``)
        self.skin = params.neighbor_skin * params.h
        self.grid = HashGrid(state.n, params.h + self.skin, params.capacity,
                             grow=params.max_neighbors == 0,
                             cut=params.h if self.skin > 0.0 else None)
        self.periodic = tuple(bool(q) for q in periodic)
        if any(self.periodic):
            if domain is None:
                raise ValueError("a periodic fluid needs its domain (min, max)")
            self._lo = np.asarray(domain[0], np.float64).copy()
            self.grid.set_period(self._lo, period(domain[0], domain[1], self.periodic,
                                                  self.grid.h))
            wrap(state.x, self._lo, self.grid.per)
        self._x_built = np.empty((0, 3))  # positions the kept lists were built at
        self.builds = 0  # neighbour builds, and steps that kept the lists (``neighbors``)
        self.kept = 0
        self._built_for = None  # (half lists, reorder, search) of the last build
        self._stale = False  # the lists are kept ones, built at ``_x_built``, not at x
        self.dens_kind = DENSITY_KERNEL[params.kernel]
        self.phi, self.dphi = wall_tables(params.h, params.kernel, params.spacing)
        # the walls' weight in the pressure force (``fluid.wall_pressure``): 2, the particle's
        # pressure mirrored (p_b = p_i); 1, consistent (the gradient of the wall's share of the
        # density, as SPlisHSPlasH's DFSPH); the seed's own form (Kelager) has 1
        self.wall_weight = 1.0 if params.wall_pressure == "consistent" or params.preset == "seed" \
            else 2.0
        self.dphi_p = np.ascontiguousarray(self.wall_weight * self.dphi)
        hydro = params.wall_pressure == "hydrostatic" and params.preset != "seed"
        # M_nn table of the hydrostatic wall pressure; a 1-element array switches it off
        self.mnn = (wall_moment_table(params.h, params.kernel, params.spacing) if hydro
                    else np.zeros(1))
        # the walls' viscosity (ghost lattice at the wall's velocity): artificial (normal part)
        # and, with no-slip walls, laminar (both parts: K_tt); 1-element arrays switch it off
        fluid = params.preset != "seed"
        self.wall_alpha = params.walls_alpha if fluid else 0.0
        self.wall_nu = (params.viscosity / params.rest_density
                        if fluid and params.wall_slip == "no-slip" else 0.0)
        # the walls' turbulent friction (``fluid.wall_friction``; 0 for seed), its weight over
        # the layers
        self.wall_cf = params.walls_friction
        self.wf = (wall_friction_table(params.h, params.kernel, params.spacing)
                   if self.wall_cf > 0 else np.zeros(1))
        self.knn = (wall_viscosity_table(params.h, params.kernel, params.spacing)
                    if self.wall_alpha > 0 or self.wall_nu > 0 or self.wall_cf > 0
                    else np.zeros(1))
        self.ktt = (wall_tangential_viscosity_table(params.h, params.kernel, params.spacing)
                    if self.wall_nu > 0 else np.zeros(1))
        self.kvn = self.knn  # the no-slip viscosity's normal table (the artificial's: knn)
        if self.wall_nu > 0 and params.viscosity_model == "morris":
            # Morris's pair term over the ghosts, 2 nu (rho0/rho) sum_b V W'(r) r/(r^2 + eta2)
            # 2 (v_i - v_w) = 4 nu (K_nn + 2 K_tt) (v_i - v_w), in the laminar form's
            # 20 nu [K_nn u_n + K_tt u_t] (``forces._wall_visc``): both tables (K_nn + 2 K_tt)/5
            # (the walls' artificial viscosity keeps K_nn: with alpha > 0 it read these once)
            self.kvn = self.ktt = np.ascontiguousarray((self.knn + 2.0 * self.ktt) / 5.0)
        self.pressure = SOLVERS[params.preset]()(params)
        # the Leapfrog's previous acceleration is read (and so reordered) only where the
        # solver's step goes through ``integrate`` with the Leapfrog (DFSPH integrates itself):
        # a (n, 3) permute is 0.5-0.9 ms of the peer dam break's step
        self.reads_a_prev = (params.integrator == "leapfrog"
                             and getattr(self.pressure, "integrates", True))
        self.dv = np.zeros_like(state.x)
        self.div = np.zeros(state.n)  # the force pass's pair divergence sum (wcsph_forces)
        self.drho = np.zeros(state.n)  # the density's rate (``fluid.density = "continuity"``)
        self.v_walls = np.zeros_like(state.x)  # velocities the walls' viscosity read this step
        # whether to keep them: only a wall reaction reads them (``Simulation`` sets it for
        # the steps it measures one in; a (n, 3) copy, 0.1-0.2 ms of the peer's step)
        self.keep_wall_velocities = False
        self.a_prev = state.a.copy()
        self._s3 = np.empty_like(state.x)
        self._s1 = np.empty(state.n)
        self._si = np.empty(state.n, np.int64)
        self.substep_warned = False
        self.reorder_particles = True  # cell order every step (measured in benchmarks/core.py)
        # the transport velocity's background pressure (``transport``; 0: off), and v~ - v of
        # the last step, which the particles carry (reordered with them)
        self.p_b = params.transport_velocity * params.rest_density * params.c0 ** 2
        self.dv_transport = np.zeros((state.n if self.p_b > 0.0 else 0, 3))
        self._a_b = np.zeros_like(self.dv_transport)
        self.transport_warned = False  # of a free surface (``transport_forces``), once
        # half lists (each pair once, scattered to j) where every pair pass of the solver
        # has a half-list form: wcsph and dfsph without surface tension or transport velocity
        # (measured in docs/performance.md)
        self.half_supported = (params.preset != "seed" and params.surface_tension == 0.0
                               and not any(self.periodic) and self.p_b == 0.0)
        self.half_pairs = self.half_supported  # off: full lists (the reference; tests)
        # wcsph's summation density from the kept lists' refine pass (off: its own pass over
        # the pairs; benchmarks/core.py --compare-fused)
        self.fuse_density = True
        self.search = params.neighbor_search
        # solver-owned per-particle arrays to reorder
        self.extra_arrays: list[np.ndarray] = [self.dv_transport] if self.p_b > 0.0 else []
        self._fresh = False  # neighbour lists built for the current positions (by ``plan``)
        self._pair_sums = False  # the refine pass summed the density's pairs (``density``)
        self._wsum = np.zeros(0)
        self._free_idx = np.empty(0, np.int64)
        self.free_checked = 0  # free particles whose clearance the last step bound searched

    # -- recipe ---------------------------------------------------------------------------
    def step(self, dt: float):
        """One step of size ``dt`` (the caller chose it with ``plan`` or ``max_dt``, which build
        the neighbour lists that this step then uses; else it builds them)."""
        self.current_neighbors()
        self.pressure.advance(self, dt)
        self._fresh = False
        self._pair_sums = False  # they were of the positions before the step
        s = self.state
        self.wrap_positions()
        s.dt_prev = dt
        s.t += dt
        s.steps += 1

    def wrap_positions(self):
        """In a periodic domain, put positions that left through a periodic face back in at
        the opposite one (``periodic.wrap``); nothing in an open one."""
        if self.grid.periodic:
            wrap(self.state.x, self._lo, self.grid.per)

    def neighbors(self, rebuild: bool = False):
        """Reorder the particles into cell order and build the neighbour lists; with a skin
        (``fluid.neighbor_skin``) keep the lists instead while they still hold every pair
        within h (``lists_hold``), unless ``rebuild``, and take from them the pairs within h
        at the current positions (``HashGrid.refine``: a pass over the lists, not the cells),
        so that the pair passes read no pair of the skin."""
        s = self.state
        with self.timer("neighbors"):
            want = self._list_kind()
            if not rebuild and want == self._built_for and self.lists_hold():
                # the kept lists' pairs within h now (and wcsph's density pair sums)
                self._pair_sums = self.grid.refine(s.x, self._density_sums())
                self.kept += 1
                self._stale = True
                self._fresh = True
                return
            if self.reorder_particles:
                self.reorder(self.grid.spatial_order(s.x))
            self._build(s.x, want)
            self._stale = False
        self._fresh = True

    def _density_sums(self):
        """``(kind, wsum)`` for the refine pass to sum the summation density's pairs into
        (``kept_lists``: FUSED_DENSITY), or None where the step has no summation density
        pass to spare (dfsph sums it in its first pass; the continuity advances it)."""
        P = self.params
        if not self.fuse_density or P.preset != "wcsph" or P.density != "summation":
            return None
        if self._wsum.shape[0] != self.state.n:
            self._wsum = np.zeros(self.state.n)
        return self.dens_kind, self._wsum

    def lists_hold(self) -> bool:
        """Whether the lists of the last build still hold every pair within h: they reach
        h + skin, so while no particle has moved more than skin / 2 since, no pair within h
        can be missing (the Verlet criterion). False without a skin or for a changed particle
        count."""
        s = self.state
        if self.skin <= 0.0 or self._x_built.shape != s.x.shape or self.grid.n != s.n:
            return False
        return max_moved2(s.x, self._x_built, self.grid.per) <= (0.5 * self.skin) ** 2

    def kept_lists_at(self):
        """The positions the kept lists were built at (a checkpoint saves them), or None
        when the lists are rebuilt every step."""
        if self.skin > 0.0 and self._built_for is not None:
            return self._x_built
        return None

    def restore_lists(self, x_built):
        """Rebuild the kept lists a checkpoint's run had, from the positions they were built
        at (``kept_lists_at``; None: none kept, the next step builds). The particles are still
        in the cell order of ``x_built`` (kept lists are not reordered), so the build gives
        the same lists, and a resumed run reproduces the uninterrupted one bit for bit."""
        self._fresh = False
        self._built_for = None
        if x_built is None or self.skin <= 0.0 or x_built.shape != self.state.x.shape:
            return
        with self.timer("neighbors"):
            self.grid.spatial_order(x_built)  # the cells of x_built (the order is theirs)
            self._build(x_built, self._list_kind())
        self._pair_sums = False  # of x_built, not of the particles' positions
        self._stale = True

    def _list_kind(self) -> tuple:
        """(half lists, reorder, search): what a build now makes; kept lists of another kind
        are rebuilt."""
        return (self.half_pairs and self.half_supported, self.reorder_particles, self.search)

    def _build(self, x, kind):
        """Lists of ``kind`` (``_list_kind``) at ``x``, which a skin remembers (``lists_hold``
        measures the moves from it)."""
        half, reorder, search = kind
        self._pair_sums = self.grid.build(x, dense=reorder and search == "cells", half=half,
                                          density=self._density_sums())
        self.builds += 1
        self._built_for = kind
        if self.skin > 0.0:
            if self._x_built.shape != x.shape:
                self._x_built = np.empty_like(x)
            self._x_built[:] = x

    def current_neighbors(self):
        """``neighbors`` unless they were built since the last step (by ``plan``). Whoever
        moves particles between ``plan`` and ``step`` calls ``neighbors`` again."""
        if not (self._fresh and self.grid.n == self.state.n):
            self.neighbors()

    def reorder(self, order):
        """Put every per-particle array into ``order`` (kept lists no longer apply)."""
        self._built_for = None
        self._pair_sums = False
        s = self.state
        # not ``a``: every solver's force pass rewrites it before the step reads it, and the
        # step bound reads only its largest norm (0.24 ms of the peer dam break's step)
        for name in ("x", "v"):
            arr = getattr(s, name)
            gather_rows(arr, order, self._s3)
            setattr(s, name, self._s3)
            self._s3 = arr
        for arr3 in ([self.a_prev] if self.reads_a_prev else []) + [a for a in self.extra_arrays
                                                                    if a.ndim == 2]:
            permute_rows(arr3, order, self._s3)
        for arr in [s.rho, s.p] + [a for a in self.extra_arrays if a.ndim == 1]:
            permute(arr, order, self._s1)
        gather(s.ids, order, self._si)
        s.ids, self._si = self._si, s.ids
        if self.walls.count:
            self.walls.reorder(order)

    def density(self):
        """Summation density (with self and walls) into ``state.rho``, over the lists built;
        from the refine pass's pair sums where it made them at these positions (kept lists,
        FUSED_DENSITY: a pass over the particles, not the pairs)."""
        P, s, G = self.params, self.state, self.grid
        if self._pair_sums:
            self._pair_sums = False
            density_from_sums(self._wsum, s.mass, P.h, self.dens_kind, P.rest_density,
                              self.walls.ds, self.phi, s.rho)
        elif G.half:
            summation_density_half(s.x, G.hnbr, G.hcnt, G.hone, G.rows, s.mass, P.h, self.dens_kind,
                                   P.rest_density, self.walls.ds, self.phi, G.scatter(1), s.rho)
        else:
            summation_density(s.x, G.nbr, G.cnt, s.mass, P.h, self.dens_kind, P.rest_density,
                              self.walls.ds, self.phi, G.per, s.rho)

    def density_rate(self):
        """The continuity equation's density rate (``continuity``) into ``drho``, over the
        lists built."""
        P, s, G, W = self.params, self.state, self.grid, self.walls
        if self.drho.shape[0] != s.n:
            self.drho = np.zeros(s.n)
        args = (P.h, KERNEL_NAMES[P.kernel], P.density_diffusion, P.c0, self.g, P.rest_density,
                W.ds, W.g, W.v, self.dphi)
        if G.half:
            continuity_rate_half(s.x, s.v, s.rho, G.hnbr, G.hcnt, G.hone, G.rows, s.mass, *args,
                                 G.scatter(1), self.drho)
        else:
            continuity_rate(s.x, s.v, s.rho, G.nbr, G.cnt, s.mass, *args, G.per, self.drho)

    def wall_hydrostatic(self, a):
        """Add the hydrostatic part of the walls' mirrored pressure to ``a`` (when on)."""
        if self.walls.count and self.mnn.shape[0] > 1:
            wall_hydrostatic(self.walls.ds, self.walls.g, self.phi, self.mnn, self.g, self.params.h,
                             a)

    def wall_viscosity(self, a):
        """Add the walls' viscosity to ``a`` (when on: artificial, and laminar at no-slip
        walls); keeps the velocities it read (``v_walls``) for the walls' reaction when
        ``keep_wall_velocities``."""
        P = self.params
        if self.walls.count and self.knn.shape[0] > 1:
            if self.keep_wall_velocities:
                self.v_walls[:] = self.state.v
            wall_viscosity(self.state.v, self.state.rho, self.walls.ds, self.walls.g,
                           self.walls.v, self.knn, self.kvn, self.ktt, self.wall_alpha, P.c0,
                           self.wall_nu, P.h, P.rest_density, self.wall_cf, self.wf, a)

    def transport_forces(self, a):
        """With a transport velocity (``transport``): add the extra stress's acceleration to
        ``a`` and keep the background pressure's (``_a_b``) for ``transport_drift``."""
        if self.p_b > 0.0:
            P, s, G, W = self.params, self.state, self.grid, self.walls
            k = transport_forces(s.x, s.v, s.rho, self.dv_transport, G.nbr, G.cnt, s.mass, P.h,
                                 KERNEL_NAMES[P.kernel], self.p_b, P.rest_density, W.ds, W.g,
                                 self.dphi, G.per, a, self._a_b)
            if k and not self.transport_warned:
                self.transport_warned = True
                warnings.warn(
                    f"fluid.transport_velocity: {k} of {s.n} particles have a free "
                    f"surface's density (at most {C_FREE:g} rho0); the transport velocity "
                    f"is for confined flows: it leaves them out, but water with a free "
                    f"surface does not come to rest with it (docs/method.md, \"Transport "
                    f"velocity\")", RuntimeWarning, stacklevel=2)

    def transport_drift(self, dt: float):
        """With a transport velocity: move the particles on by ``dt (v~ - v)`` after the
        integrator's drift, ``v~ - v = dt/2 a_b`` (``transport``)."""
        if self.p_b > 0.0:
            transport_drift(self.state.x, self._a_b, dt, self.dv_transport)

    @property
    def wall_p(self):
        """The pressure the wall terms applied this step (the walls' reaction reads it)."""
        return getattr(self.pressure, "p_wall", self.state.p)

    def integrate(self, dt: float):
        s = self.state
        with self.timer("integration"):
            if self.params.integrator == "leapfrog":
                if s.steps == 0:
                    self.a_prev[:] = s.a
                leapfrog_step(s.x, s.v, s.a, self.a_prev, self.dv, dt, s.dt_prev)
            else:
                euler_step(s.x, s.v, s.a, self.dv, dt)

    # -- time step ------------------------------------------------------------------------
    def max_dt(self) -> float:
        """The stable step now (all bounds of ``integrate.stable_dt``; the displacement bound
        over the bound particles, and the free ones' own, ``free_dt``)."""
        P, s = self.params, self.state
        self.current_neighbors()
        v_max, a_max = max_norms(s.v, s.a)
        v_bound, v_free = split_speeds(s.v, self.grid.deg, self.walls.d, P.h)
        move = self.pressure.max_displacement
        # the density diffusion (``continuity``) is a diffusion of coefficient delta (h/2) c0:
        # the viscous bound holds it too (delta = 1 at the acoustic step ran away in 0.04 s)
        nu = P.viscosity / P.rest_density
        if P.density == "continuity":
            nu = max(nu, P.density_diffusion * 0.5 * P.h * P.c0)
        dt = stable_dt(P.h, P.radius, self.pressure.sound, nu,
                       v_max, a_max if s.steps else float(np.linalg.norm(self.g)), P.cfl,
                       move, v_bound)
        if v_free * dt > move * P.radius:
            dt = min(dt, self.free_dt(move * P.radius, v_bound))
        return min(dt, P.dt_max) if P.dt_max > 0 else dt

    def free_dt(self, move: float, v_cut: float) -> float:
        """The step the free particles faster than ``v_cut`` allow: each may move its
        ``integrate.free_allowance`` (its clearance searched out to 2 h)."""
        P, s = self.params, self.state
        if self._stale:
            self.neighbors(rebuild=True)  # the clearance searches the cells of x, not of x_built
        if self._free_idx.shape[0] != s.n:
            self._free_idx = np.empty(s.n, np.int64)
        k = fast_free(s.v, self.grid.deg, self.walls.d, P.h, v_cut, self._free_idx)
        self.free_checked = k
        if k == 0:
            return math.inf
        idx = self._free_idx[:k]
        clear = np.empty(k)
        self.grid.clearance(s.x, idx, 2.0 * P.h, clear)
        speed = np.linalg.norm(s.v[idx], axis=1)
        return float(np.min(free_allowance(clear, P.h, P.radius, move) / speed))

    def plan(self, remaining: float = math.inf) -> tuple[float, int]:
        """(dt, substeps) for the next step: the fixed dt split to the stable bound, or the
        adaptive CFL step; never past ``remaining``, and never a sliver: within EQUAL_STEPS
        steps of it the time to ``remaining`` is split into the fewest equal steps of at most
        the step (``_no_sliver``), so the last step before a frame is as long as the others."""
        P = self.params
        bound = self.max_dt()
        if P.dt > 0:
            target = _no_sliver(P.dt, remaining)
            n = max(1, math.ceil(target / bound * (1 - 1e-12)))
            if n > 1 and not self.substep_warned:
                self.substep_warned = True
                warnings.warn(
                    f"fluid.dt = {P.dt:g} s is above the stability bound {bound:.3g} s; "
                    f"sub-stepping ({n} substeps per step now)", RuntimeWarning, stacklevel=3)
            return target / n, n
        return _no_sliver(bound, remaining), 1

    def advance(self, duration: float):
        """Advance by ``duration`` seconds in stable steps (no walls updated: a free fluid)."""
        end = self.state.t + duration
        while self.state.t < end - 1e-12:
            dt, n = self.plan(end - self.state.t)
            for _ in range(n):
                self.step(dt)

    # -- diagnostics ----------------------------------------------------------------------
    def density_error(self) -> tuple[float, float]:
        """(mean, max) of max(rho/rho0 - 1, 0): compression only, as SPlisHSPlasH reports."""
        mean, most = compression(self.state.rho, float(self.params.rest_density))
        return float(mean), float(most)
