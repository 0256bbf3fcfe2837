"""Constant fluid parameters (``FluidParams``) and the three presets.

``FluidParams`` is frozen and validated: it derives its own values (smoothing length, particle
radius, speed of sound, stiffness) and rejects unknown keys with the closest valid name.

Presets
-------
``seed``   the method of the source report (Bergman & Forsberg 2021, table 1; after Kelager 2006):
           poly6 density with self, linear EOS ``p = k (rho - rho0)``, spiky pressure gradient,
           viscosity Laplacian, colour-field surface tension with threshold ``l``, XSPH 0.5,
           Leapfrog, fixed step 0.02 s (sub-stepped to the stability bound when needed).
``wcsph``  weakly compressible SPH with the Tait EOS ``p = B((rho/rho0)^gamma - 1)``,
           ``B = rho0 c0^2 / gamma`` (Becker & Teschner 2007; Monaghan 1994), cubic-spline or
           Wendland kernel, artificial (Monaghan 1992) or laminar (Morris 1997) viscosity,
           CFL-adaptive step.
``dfsph``  divergence-free SPH (Bender & Koschier 2015): implicit density and divergence solves;
           the cubic spline at a support of at most 2 spacings (DFSPH_SUPPORT).
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import warnings
from dataclasses import dataclass, field

PRESETS = ("seed", "wcsph", "dfsph")
# the smallest artificial viscosity that keeps water at rest at rest (FluidParams.alpha): below it
# FluidParams warns
MIN_ALPHA = 0.05
# the walls' artificial viscosity where the fluid has none and its density is the continuity's
# (FluidParams.wall_alpha)
CONTINUITY_WALL_ALPHA = 0.5
# DFSPH_SUPPORT: dfsph's density and divergence solves are Jacobi iterations on DFSPH's diagonal
# (Bender & Koschier 2015), which hold for the cubic spline at its support of 2 spacings (as
# SPlisHSPlasH's 4 r) and run away at larger supports or with the Wendland kernel. Measured
# 2026-12-25, the hydrostatic tank at 12.5 mm (0.25 m square, 0.15 m deep, 4,800 particles,
# gravity ramped in, 1 s): cubic at 1.8 and 2 spacings at rest (fastest particle 0.03 and
# 0.05 m/s, none escaped); at 2.2 spacings 2.5 m/s and one escaped, at 2.4 4.3 m/s; Wendland at
# 3 spacings 1,467 escaped, at 2 spacings 774. In a periodic box the error's fastest mode grows
# 2.2x an iteration at 2.2 spacings, 3.2x at 2.5, 5.8x at 3 (1.6x at 2: a closed box's
# compression cannot be met at all: docs/validation.md, "Viscous flows")
DFSPH_MAX_SUPPORT = 2.0
# the largest skin-friction coefficient ``fluid.wall_friction`` takes: ten times a rough
# channel's (C_f = g n^2 / R^(1/3), Manning's n = 0.03 s/m^(1/3), R = 0.1 m: 0.019)
MAX_WALL_FRICTION = 0.2
# the walls' skin friction where ``fluid.wall_friction`` is left out (free-slip walls of wcsph and
# dfsph): Blasius's smooth-bed law, C_f = 0.0791 Re^(-1/4) with Re = 4 U R / nu, is 0.0035-0.0066
# for water at 1-2 m/s and 5-50 mm deep (the dam breaks' sheets); measured 2026-12-25
# (docs/validation.md): SPHERIC test 2 at 25 mm 3.37 cm against 3.58 without, 3.65 with 0.01
# (dfsph; wcsph 3.94 against 3.77), the dam-break front at 6 mm 0.159 against 0.260
WALL_FRICTION = 0.005
INTEGRATORS = ("euler", "leapfrog")
KERNELS = ("poly6", "cubic", "wendland")
VISCOSITY_MODELS = ("kelager", "artificial", "laminar", "morris")
WALL_PRESSURES = ("hydrostatic", "mirror", "consistent")
WALL_SLIPS = ("free", "no-slip")
DENSITIES = ("summation", "continuity")


class ConfigError(ValueError):
    """A bad configuration value; the message names the key (and the file when known)."""


def suggest(key: str, valid) -> str:
    m = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    return f" (did you mean '{m[0]}'?)" if m else ""


# Every value a preset does not set (``_PRESET_DEFAULTS``) takes its default here.
_COMMON_DEFAULTS = dict(
    spacing=0.02, smoothing_length=0.0, kernel="cubic", rest_density=1000.0, gas_constant=30.0,
    sound_speed=0.0, gamma=7.0, viscosity=1.0e-3, viscosity_model="artificial", alpha=0.1,
    surface_tension=0.0, surface_threshold=7.0, xsph=0.0, integrator="leapfrog", dt=0.0, cfl=0.2,
    dt_max=0.0, max_neighbors=0, neighbor_skin=0.0, neighbor_search="cells",
    density_tolerance=0.001, divergence_tolerance=0.001, max_iterations=100,
    min_density_iterations=2, warm_start=False,
    clamp_negative_pressure=True, density="summation", density_diffusion=0.1,
    wall_alpha=None, shifting=0.0, transport_velocity=0.0,
    wall_pressure="hydrostatic", wall_slip="free", wall_friction=None, contact_distance=1.0,
    height=1.0, gravity=9.81,
)

_PRESET_DEFAULTS = {
    "seed": dict(
        kernel="poly6", neighbor_search="hash", rest_density=997.0, gas_constant=30.0, viscosity=0.8e-3,
        viscosity_model="kelager", surface_tension=0.0728, surface_threshold=7.0, xsph=0.5,
        integrator="leapfrog", dt=0.02, cfl=0.0,
    ),
    "wcsph": dict(
        kernel="cubic", rest_density=1000.0, viscosity=1.0e-3, viscosity_model="artificial",
        alpha=0.1, surface_tension=0.0, xsph=0.0, integrator="leapfrog", dt=0.0, cfl=0.2,
        contact_distance=0.5, neighbor_skin=0.1,
    ),
    "dfsph": dict(
        kernel="cubic", rest_density=1000.0, viscosity=1.0e-3, viscosity_model="artificial",
        alpha=0.15, surface_tension=0.0, xsph=0.0, integrator="euler", dt=0.0, cfl=0.4, dt_max=0.005,
        contact_distance=0.5, warm_start=True,
    ),
}


@dataclass(frozen=True)
class FluidParams:
    """Constant parameters of the fluid. SI units throughout.

    Every value left out (None) takes the preset's default (``FluidParams.defaults``), so
    ``FluidParams(preset="dfsph", spacing=0.01)`` equals
    ``FluidParams.from_preset("dfsph", spacing=0.01)`` and a scene's ``[fluid]`` table
    (``dataclasses.replace`` keeps every value but those it is given, so it does not change
    presets: build the new preset's parameters instead).

    spacing            initial particle spacing s, m (particle radius = s/2)
    smoothing_length   kernel support radius h, m (0: derived, 2 s, or 3 s for Wendland); dfsph
                       at most 2 s (``DFSPH_MAX_SUPPORT``: its solves run away above)
    rest_density       rho0, kg/m^3
    gas_constant       k of the linear EOS (seed), Pa m^3/kg
    sound_speed        c0 of the Tait EOS, m/s (0: 10 x sqrt(2 g H) for fluid height H)
    gamma              Tait exponent
    viscosity          dynamic viscosity mu, Pa s (kelager, laminar and morris models)
    viscosity_model    "artificial" (Monaghan 1992, ``alpha``), "laminar" (Monaghan 2005's form
                       of Morris 1997), "morris" (Morris, Fox & Zhu 1997: the physical
                       viscosity's value on the particles' lattice, 1.02 of nu lap v against
                       the laminar form's 1.48 for a Taylor-Green vortex; the choice for drag
                       and channel flows: ``fluid.forces`` and docs/validation.md), "kelager"
                       (the seed's)
    alpha              artificial viscosity coefficient (Monaghan); wcsph 0.1: with 0.02 water at
                       rest in a tank kept 0.26 J of sloshing per 9.4 kg (vrms 0.24 m/s) and
                       the dam-break front ran 0.23 ahead; 0.1 gives 0.03 J and 0.16. dfsph 0.15,
                       measured 2026-12-13 on the Martin & Moyce dam break (front RMS at 12 / 8
                       mm) and the hydrostatic tank (bottom pressure): alpha 0.1 0.077 / 0.22,
                       -0.5%; 0.15 0.039 / 0.18, -1.5%; 0.2 0.047 / 0.12, -2.0%; 0.3 0.080 /
                       0.081. The implicit solver's large steps carry less numerical dissipation
                       than wcsph's (0.048 at 12 mm with 0.1); the viscosity acts only between
                       approaching particles, so in water at rest it carries a little weight.
                       With the summation density keep alpha >= 0.05 in tanks under gravity: at
                       0 (and with the laminar model alone) water at rest boils (wcsph rms 28
                       mm/s -> 1.1 m/s in 0.6 s, dfsph -> 0.2 m/s); wcsph with ``density =
                       "continuity"`` stays at rest at alpha 0 (see there). The mirrored wall force, 2 p_i rho0 grad Phi, is twice the
                       energy-consistent one (p_i rho0 grad Phi: the derivative of the internal
                       energy through the wall's share of the density), and does net work as the
                       pressure fluctuates; with 1 p_i (``wall_pressure = "consistent"``) it
                       stops, but the first layer at a wall sits compressed. alpha 0.05: wcsph 30
                       mm/s, dfsph 10 mm/s after 2 s. Below 0.05, or without the artificial model,
                       wcsph and dfsph warn (``MIN_ALPHA``), but for wcsph with
                       ``wall_pressure = "consistent"`` (which does not pump: see there) or
                       with ``density = "continuity"`` and ``walls_alpha`` at least 0.05
    surface_tension    sigma, N/m (0 switches it off at no cost)
    surface_threshold  colour-field gradient threshold l, 1/m
    xsph               XSPH epsilon (0 switches it off at no cost)
    dt                 fixed step, s (0 = adaptive); sub-stepped when above the stable bound
    cfl                CFL number of the adaptive step, ``dt = cfl h / (c + v_max)``; for dfsph
                       (no sound speed) particle diameters per step, ``dt = cfl 2r / v_max``;
                       v_max over the particles that touch water or a wall (free spray has its
                       own, looser bound: ``integrate.free_allowance``)
    dt_max             largest adaptive step, s (0: no cap; dfsph 0.005)
    neighbor_search    "hash": the report's spatial hash table every step; "cells": the dense
                       cell ranges of the per-step reorder (same neighbours, faster; falls back
                       to the hash when the fluid is too spread out for a dense grid)
    neighbor_skin      Verlet skin, a share of h: the lists hold the pairs within (1 + skin) h and
                       are kept while no particle has moved more than skin h / 2 since they were
                       built (then no pair within h can be missing), instead of being rebuilt every
                       step; each step a pass over them keeps the pairs within h for the pair
                       passes. 0: rebuilt every step (dfsph, seed); wcsph 0.1, whose acoustic step
                       moves the water little (docs/performance.md, "Kept neighbour lists":
                       the peer dam break 1.14x, a calm tank 1.5-1.6x; dfsph's CFL step moves
                       the fastest particle 0.2 h, so its lists would be rebuilt every step
                       anyway)
    max_neighbors      neighbour-list capacity per particle (0: twice the rest count within the
                       lists' reach (1 + neighbor_skin) h, plus 8);
                       overflow is an error that says so, never silent. It counts neighbours
                       in the full sense (self included) also where wcsph and dfsph use half
                       lists (each pair once; their rows widen as needed)
    density_tolerance  DFSPH mean density error tolerance (relative)
    divergence_tolerance DFSPH divergence tolerance: the mean density change rate times dt, i.e.
                       the relative compression the remaining divergence would cause over one
                       step (SPlisHSPlasH's maxErrorV; 0.001 = 0.1%)
    max_iterations     DFSPH iteration cap per solve
    min_density_iterations DFSPH: the density solve makes at least this many iterations, then
                       goes on while the mean compression is over ``density_tolerance``; 2 as
                       Bender & Koschier 2015 and SPlisHSPlasH, 0-``max_iterations`` allowed
    warm_start         DFSPH: the density solve starts from a share of the last step's
                       pressure: true (dfsph's default) for ``dfsph.WARM_START`` (0.8), false
                       for none, or the share itself, a number in [0, 1] (measured 2026-12-13:
                       hydrostatic bottom pressure -0.75% against -1.5% cold, dam-break front
                       0.044 against 0.039, water at rest 5-7 mm/s rms; before the
                       ghost-lattice walls it biased the bottom pressure by +9%). 0.5 in the
                       form for physical viscosity (``shifting`` below): 2026-12-25, issue 33's
                       still tank 21.9 mm/s rms at 2 s and 14.5 density iterations a step,
                       against 21.5 and 24.5 without and 26.9 and 6.2 at 0.8
    contact_distance   contacts hold particle centres this many radii r from colliders whose
                       walls are volume-mapped (primitives, cached mode), in [0.1, 1]; meshes
                       and direct mode keep r (``ColliderSet.contact_distance``). 1 for seed (its
                       walls are the contacts alone); 0.5 for wcsph and dfsph, whose walls repel
                       through the density: under its own weight the first layer settles a
                       little below r, and contacts at r held it there compressed (measured,
                       hydrostatic tank at 12.5 mm: dfsph mean density error 0.24% and bottom
                       pressure -2.5% with contacts at r; 0.10% and -0.5% at 0.5 r).
                       SPlisHSPlasH has no contacts at all; here they stay as the safety net
    wall_pressure      "hydrostatic": the walls mirror the particle's pressure plus the
                       hydrostatic difference across the wall (Adami et al. 2012; floating bodies
                       obey Archimedes); "mirror": the particle's own pressure (p_b = p_i);
                       "consistent": the wall force is the gradient of the internal energy
                       through the wall's share of the density, -p_i/rho_i^2 rho0 grad Phi (half
                       the mirrored force; SPlisHSPlasH's DFSPH form), and no hydrostatic term:
                       it does no net work, so wcsph water at rest with alpha 0 and laminar
                       viscosity stays in its tank (measured 2026-12-22, 0.4 m tank, 20 mm,
                       settle 0.5 s: rms 112 -> 69 mm/s from 0.5 to 2.5 s and none escaped,
                       against 4,262 of 6,000 escaped with "hydrostatic"), but the first layer
                       at a wall sits compressed: bottom pressure read from the particles +21%,
                       a held box's force -12% (docs/method.md, "Walls"). The seed preset always
                       mirrors (the report's method)
    density            "summation" (default): rho from the particles' positions, summed every
                       step (``fluid/density.py``); "continuity" (wcsph only): rho is a state
                       advanced by the continuity equation with density diffusion and the walls'
                       rate (``fluid/continuity.py``; Monaghan 1992, Molteni & Colagrossi 2009,
                       Fourtakas et al. 2019): the choice for physical viscosity (``alpha = 0``,
                       laminar or Morris). Measured 2026-12-22, the 0.4 m tank of issue 33 (20
                       mm, 6,000 particles, settle 0.5 s, alpha 0, laminar): rms 21 mm/s after
                       2 s and none escaped, against 3.9 m/s and 1,485 escaped with the summation
                       (docs/method.md, "Walls"); bottom pressure +0.17%, a held box's force +0.3%
    density_diffusion  delta of the continuity's density diffusion, in [0, 1] (0.1, as
                       DualSPHysics and Antuono et al. 2010; it joins the viscous step bound)
    wall_alpha         the walls' artificial viscosity (Monaghan's, normal part, approaching
                       particles only, against the wall's velocity: ``forces._wall_visc``);
                       left out (None), ``walls_alpha`` derives it: ``alpha`` under the
                       artificial model, else 0, and at least 0.5 with the continuity density
                       (``CONTINUITY_WALL_ALPHA``), which the
                       mirrored walls' pumping needs: the same tank with alpha 0 reached 69 mm/s
                       after 3 s with none at the walls, 27 with 0.1, 21 with 0.5. It acts along
                       the wall's normal only: no drag along a body's surface
    shifting           DFSPH's particle shifting coefficient A (``fluid/shifting.py``; Lind et
                       al. 2012, Skillen et al. 2013): after the drift each particle moves down
                       the gradient of its concentration by ``D = min(A h U dt, 0.02 h^2)``
                       times it (U the fastest particle), which relaxes the disorder that
                       DFSPH's solves otherwise feed into the motion of water without
                       artificial viscosity. 0 (default): off; in [0, 10]. The choice for
                       physical viscosity with dfsph (with ``warm_start = 0.5``): measured
                       2026-12-25, issue 33's tank (0.4 m, 20 mm, settle 0.5 s, alpha 0,
                       laminar, ``wall_alpha`` 0.5, no warm start): rms 22 mm/s after 2 s with
                       A = 2, against 68 without (112 at half the step); the warm start's
                       share 0.5 keeps it (21.9) at 14.5 density iterations a step against 24.5
                       (docs/method.md, "Particle shifting")
    transport_velocity wcsph's transport-velocity formulation (``fluid/transport.py``; Adami,
                       Hu & Adams 2013): the particles move with ``v + dt/2 a_b``, ``a_b`` the
                       pressure gradient of a background pressure ``p_b = transport_velocity
                       rho0 c0^2`` (which keeps them evenly spread), and the momentum takes the
                       extra stress of the difference. 0 (default): off; in [0, 10]; 1 is
                       Adami et al.'s ``p_b``. For confined flows without a free surface
                       (periodic boxes, filled channels: at a free surface it pushes the
                       particles out, and the solver warns; ``fluid/transport.py``); with the
                       summation density. Measured 2026-12-25, the
                       Taylor-Green vortex at Re = 100 (Wendland kernel, a relaxed start): the
                       energy's decay rate within 1.0% / 0.03% of the exact at 25 / 50
                       particles per period; without it 1.20x the exact at 25 (the same start)
    wall_slip          "free" (default): walls exert no tangential viscous force; "no-slip": the
                       walls add the laminar viscosity of ``viscosity`` against ghosts moving at
                       2 v_wall - v_i (Adami, Hu & Adams 2012), whatever ``viscosity_model`` the
                       fluid uses (not for seed; Morris's form with ``viscosity_model =
                       "morris"``); measured 2026-12-22, a slab sliding over a floor loses 1.010
                       of the momentum of Stokes' first problem with Morris's viscosity (wcsph
                       and dfsph), 0.81 (wcsph) and 0.83 (dfsph) with the laminar form
    wall_friction      the walls' skin-friction coefficient C_f: a tangential shear stress
                       ``tau = rho0 C_f |u_t| u_t`` of the velocity ``u_t`` along the wall,
                       relative to it (a turbulent boundary layer's quadratic law, which no
                       particle resolves), shared over the particles within the support so that
                       a rest lattice's layers take ``tau`` per unit area (``forces._wall_visc``),
                       and its reaction on bodies. Left out (None): ``WALL_FRICTION`` (0.005,
                       Blasius's smooth bed) at free-slip walls of wcsph and dfsph, 0 at no-slip
                       walls (their laminar viscosity resolves the shear) and for seed; in [0,
                       0.2]. Measured 2026-12-25 (docs/validation.md): the dam-break front's
                       RMS against Martin & Moyce at 12 / 8 / 6 mm 0.052 / 0.134 / 0.159 (dfsph;
                       0.044 / 0.205 / 0.260 without), SPHERIC test 2 at 25 mm 3.37 cm (3.58;
                       wcsph 3.94 against 3.77)
    """

    preset: str = "wcsph"
    spacing: float = None
    smoothing_length: float = None
    kernel: str = None
    rest_density: float = None
    gas_constant: float = None
    sound_speed: float = None
    gamma: float = None
    viscosity: float = None
    viscosity_model: str = None
    alpha: float = None
    surface_tension: float = None
    surface_threshold: float = None
    xsph: float = None
    integrator: str = None
    dt: float = None
    cfl: float = None
    dt_max: float = None
    max_neighbors: int = None
    neighbor_skin: float = None
    neighbor_search: str = None
    density_tolerance: float = None
    divergence_tolerance: float = None
    max_iterations: int = None
    min_density_iterations: int = None
    warm_start: bool | float = None
    clamp_negative_pressure: bool = None
    density: str = None
    density_diffusion: float = None
    wall_alpha: float = None
    shifting: float = None
    transport_velocity: float = None
    wall_pressure: str = None
    wall_slip: str = None
    wall_friction: float = None
    contact_distance: float = None
    height: float = None
    gravity: float = None
    # derived (not settable)
    h: float = field(default=0.0, init=False)
    radius: float = field(default=0.0, init=False)
    c0: float = field(default=0.0, init=False)
    stiffness: float = field(default=0.0, init=False)
    capacity: int = field(default=0, init=False)

    def __post_init__(self):
        def bad(key, msg):
            raise ConfigError(f"fluid.{key}: {msg}")

        def one_of(key, choices):
            value = getattr(self, key)
            if value not in choices:
                bad(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")

        def in_range(key, lo, hi, unit=""):
            """A number (not a bool) in the closed range [lo, hi] (NaN and inf are not)."""
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and lo <= v <= hi):
                bad(key, f"must lie in [{lo:g}, {hi:g}]{unit}, got {v!r}")

        if self.preset not in PRESETS:
            bad("preset", f"unknown preset {self.preset!r}{suggest(str(self.preset), PRESETS)}; "
                f"choose one of {', '.join(PRESETS)}")
        for key, value in self.defaults(self.preset).items():
            if getattr(self, key) is None:
                object.__setattr__(self, key, value)
        for key in ("spacing", "rest_density"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                bad(key, f"must be a positive number, got {v!r}")
        for key in ("smoothing_length", "gas_constant", "sound_speed", "viscosity", "alpha",
                    "surface_tension", "surface_threshold", "dt", "cfl", "dt_max", "height"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    and v >= 0):
                bad(key, f"must be a non-negative number, got {v!r}")
        if not isinstance(self.clamp_negative_pressure, bool):
            bad("clamp_negative_pressure", f"must be true or false, got "
                f"{self.clamp_negative_pressure!r}")
        w = self.warm_start
        if not (isinstance(w, bool) or (isinstance(w, (int, float)) and math.isfinite(w)
                                        and 0.0 <= w <= 1.0)):
            bad("warm_start", f"must be true, false or a share in [0, 1], got {w!r}")
        if not 0.0 <= self.xsph <= 1.0:
            bad("xsph", f"epsilon must lie in [0, 1], got {self.xsph!r}")
        if self.kernel not in KERNELS:
            bad("kernel", f"unknown kernel {self.kernel!r}{suggest(str(self.kernel), KERNELS)}")
        if self.preset == "seed" and self.kernel != "poly6":
            bad("kernel", "the seed preset uses the report's poly6/spiky/viscosity kernels")
        if self.preset != "seed" and self.kernel == "poly6":
            bad("kernel", f"preset {self.preset} needs 'cubic' or 'wendland'")
        if self.neighbor_search not in ("hash", "cells"):
            bad("neighbor_search", f"must be 'hash' or 'cells', got {self.neighbor_search!r}")
        one_of("wall_slip", WALL_SLIPS)
        if self.wall_friction is not None:  # None: derived (``walls_friction``)
            in_range("wall_friction", 0.0, MAX_WALL_FRICTION, " (a skin-friction coefficient C_f)")
        if self.wall_friction and self.preset == "seed":
            bad("wall_friction", "the walls' friction is for the wcsph and dfsph presets "
                "(the seed's walls are its contacts)")
        one_of("density", DENSITIES)
        if self.density == "continuity" and self.preset != "wcsph":
            bad("density", f"'continuity' is for the wcsph preset (dfsph and seed sum the "
                f"density from the positions), got preset {self.preset!r}")
        if self.wall_alpha is not None:  # None: derived (``walls_alpha``), also after ``replace``
            in_range("wall_alpha", 0.0, 10.0)
        in_range("shifting", 0.0, 10.0)
        if self.shifting > 0.0 and self.preset != "dfsph":
            bad("shifting", f"particle shifting is for the dfsph preset (wcsph: density = "
                f"'continuity'), got preset {self.preset!r}")
        in_range("transport_velocity", 0.0, 10.0, " (of rho0 c0^2)")
        if self.transport_velocity > 0.0 and (self.preset != "wcsph"
                                               or self.density != "summation"):
            bad("transport_velocity", f"the transport velocity is for the wcsph preset with the "
                f"summation density, got preset {self.preset!r} with density {self.density!r}")
        in_range("density_diffusion", 0.0, 1.0)
        one_of("wall_pressure", WALL_PRESSURES)
        in_range("contact_distance", 0.1, 1.0, " (particle radii)")
        if self.integrator not in INTEGRATORS:
            bad("integrator", f"unknown integrator {self.integrator!r}"
                f"{suggest(str(self.integrator), INTEGRATORS)}; choose euler or leapfrog")
        if self.viscosity_model not in VISCOSITY_MODELS:
            bad("viscosity_model", f"unknown model {self.viscosity_model!r}"
                f"{suggest(str(self.viscosity_model), VISCOSITY_MODELS)}")
        if self.dt == 0.0 and self.cfl == 0.0:
            bad("cfl", "set either a fixed dt or a positive cfl")
        if self.cfl > 1.0:
            bad("cfl", f"must be at most 1, got {self.cfl}")
        if self.gamma < 1.0:
            bad("gamma", f"must be at least 1, got {self.gamma}")
        if not (isinstance(self.max_neighbors, int) and (self.max_neighbors == 0
                                                          or 8 <= self.max_neighbors <= 1024)):
            bad("max_neighbors", f"must be 0 (derived) or an integer in [8, 1024], "
                f"got {self.max_neighbors!r}")
        in_range("neighbor_skin", 0.0, 1.0, " (a share of h)")
        for key in ("max_iterations", "min_density_iterations"):
            v = getattr(self, key)
            if not (isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 10_000):
                bad(key, f"must be an integer in [0, 10000], got {v!r}")
        if self.max_iterations < 1:
            bad("max_iterations", f"must be at least 1, got {self.max_iterations}")
        if self.min_density_iterations > self.max_iterations:
            bad("min_density_iterations", f"{self.min_density_iterations} is over "
                f"max_iterations = {self.max_iterations}")
        if not 0.0 < self.density_tolerance < 0.1:
            bad("density_tolerance", f"must lie in (0, 0.1), got {self.density_tolerance}")
        if not 0.0 < self.divergence_tolerance < 0.1:
            bad("divergence_tolerance", f"must lie in (0, 0.1), got {self.divergence_tolerance}")
        h = self.smoothing_length or (3.0 if self.kernel == "wendland" else 2.0) * self.spacing
        if h < self.spacing:
            bad("smoothing_length", f"{h} is smaller than the spacing {self.spacing}")
        if self.preset == "dfsph" and self.kernel != "cubic":
            bad("kernel", f"dfsph takes the cubic spline: with {self.kernel!r} its solves run "
                f"away (DFSPH_SUPPORT), got kernel {self.kernel!r}")
        if self.preset == "dfsph" and h > DFSPH_MAX_SUPPORT * self.spacing * (1.0 + 1e-9):
            bad("smoothing_length", f"dfsph's support may be at most {DFSPH_MAX_SUPPORT:g} "
                f"spacings (above, its solves run away: DFSPH_SUPPORT), got {h:g} m = "
                f"{h / self.spacing:.3g} spacings")
        v_fall = math.sqrt(2.0 * self.gravity * max(self.height, self.spacing))
        c0 = self.sound_speed or 10.0 * v_fall
        stiffness = (self.gas_constant if self.preset == "seed"
                     else self.rest_density * c0 * c0 / self.gamma)
        # wcsph's consistent walls do no net work, and the continuity's density diffusion with
        # the walls' own artificial viscosity damps what the mirrored walls pump: water at
        # rest stays at rest without the fluid's artificial viscosity
        # and dfsph's shifting with the walls' own viscosity does so for dfsph
        quiet = (self.preset == "wcsph" and (
            self.wall_pressure == "consistent"
            or (self.density == "continuity" and self.density_diffusion > 0.0
                and self.walls_alpha >= MIN_ALPHA))) or (
            self.preset == "dfsph" and self.shifting > 0.0 and self.walls_alpha >= MIN_ALPHA)
        if self.preset != "seed" and not quiet and not (self.viscosity_model == "artificial"
                                                        and self.alpha >= MIN_ALPHA):
            key, what = (("alpha", f"alpha = {self.alpha:g}")
                         if self.viscosity_model == "artificial" else
                         ("viscosity_model", f"viscosity_model = {self.viscosity_model!r} "
                          "(no artificial viscosity)"))
            grows = "1.1 m/s" if self.preset == "wcsph" else "0.2 m/s"
            warnings.warn(f"fluid.{key}: with {what}, {self.preset} water at rest "
                          f"under gravity does not stay at rest (its pressure noise grows: rms "
                          f"speed {grows} after 0.6 s in a tank at alpha 0); keep the artificial "
                          f"model with alpha >= {MIN_ALPHA} (FluidParams.alpha)"
                          + (", or set density = 'continuity'" if self.preset == "wcsph" else
                             ", or set shifting = 2, warm_start = 0.5 and wall_alpha = 0.5"
                             if self.preset == "dfsph" else ""),
                          RuntimeWarning,
                          stacklevel=3)
        reach = (1.0 + self.neighbor_skin) * h
        capacity = self.max_neighbors or int(2.0 * 4.0 / 3.0 * math.pi * (reach / self.spacing) ** 3) + 8
        object.__setattr__(self, "capacity", capacity)
        object.__setattr__(self, "h", float(h))
        object.__setattr__(self, "radius", 0.5 * self.spacing)
        object.__setattr__(self, "c0", float(c0))
        object.__setattr__(self, "stiffness", float(stiffness))

    @property
    def walls_alpha(self) -> float:
        """The walls' artificial viscosity in use: ``wall_alpha``, or where it is left out
        (None) the fluid's ``alpha`` under the artificial model, else 0, and at least
        ``CONTINUITY_WALL_ALPHA`` with the continuity density."""
        if self.wall_alpha is not None:
            return float(self.wall_alpha)
        own = self.alpha if self.viscosity_model == "artificial" else 0.0
        return float(max(own, CONTINUITY_WALL_ALPHA) if self.density == "continuity" else own)

    @property
    def walls_friction(self) -> float:
        """The walls' skin-friction coefficient in use: ``wall_friction``, or where it is left
        out (None) ``WALL_FRICTION`` at free-slip walls of wcsph and dfsph, else 0 (no-slip
        walls carry the laminar viscosity instead; the seed's walls are its contacts)."""
        if self.wall_friction is not None:
            return float(self.wall_friction)
        return WALL_FRICTION if self.preset != "seed" and self.wall_slip == "free" else 0.0

    @property
    def sound(self) -> float:
        """Speed of sound of the EOS in use, m/s (seed: sqrt(k))."""
        return math.sqrt(self.gas_constant) if self.preset == "seed" else self.c0

    @classmethod
    def settable(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

    @classmethod
    def defaults(cls, preset: str = "wcsph") -> dict:
        """The values a preset gives every settable key (``preset`` aside)."""
        values = dict(_COMMON_DEFAULTS)
        values.update(_PRESET_DEFAULTS[preset])
        return values

    @classmethod
    def from_preset(cls, preset: str = "wcsph", **overrides) -> "FluidParams":
        """Preset defaults, then ``overrides`` (unknown keys are an error naming the closest key);
        the same as ``FluidParams(preset=preset, **overrides)`` with that check first."""
        if preset not in PRESETS:
            raise ConfigError(f"fluid.preset: unknown preset {preset!r}{suggest(str(preset), PRESETS)}")
        valid = cls.settable()
        for key in overrides:
            if key not in valid or key == "preset":
                raise ConfigError(f"fluid.{key}: unknown key{suggest(key, valid)}")
        return cls(preset=preset, **overrides)
