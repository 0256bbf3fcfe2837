"""Validation against analytic and experimental references (``sph-bullet validate``).

- ``hydrostatic``: a tank of water settles; the bottom pressure is compared with
  ``rho0 g H`` and the mean density error at rest is reported (per preset).
- ``dam-break``: the square column (n^2 = 1) of Martin & Moyce (1952, Phil. Trans. R. Soc. A
  244:312, doi:10.1098/rsta.1952.0006): surge front ``Z = z/a`` against ``T = t sqrt(g/a)``,
  RMS error over the experimental points up to T = 3; residual height ``H = h/a`` reported.
  Data: ``tests/data/martin_moyce_1952_*.csv`` (copied from the project's shared reference,
  with their source lines).
- ``spheric2``: SPHERIC test 2, the MARIN dam break with a box obstacle (Kleefsman et al. 2005,
  J. Comput. Phys. 206:363; ``scenes/spheric2.toml``): water heights at the experiment's four
  probes against the measurements (``tests/data/spheric_test2_marin_water_heights_subsample.csv``,
  copied from the project's shared reference with its source lines), RMS per probe over 0-4 s.
- ``poiseuille``, ``couette``: steady plane channel flows between no-slip plates, periodic along
  the flow (``scenes/poiseuille.toml``, ``scenes/couette.toml``): the velocity profile across
  the gap against ``u = 4 V z (W - z) / W^2`` and ``u = V z / W``
  (``tests/data/poiseuille_couette_steady_pysph.csv``, copied from the project's shared
  reference with its source lines), L2 error relative to the peak, at 10 and 20 layers across
  (``--full``: 40), and the observed order of convergence.
- ``taylor-green``: the 2D Taylor-Green vortex at Re = 100 in a slab periodic on all three
  axes (wcsph with the transport velocity, from a relaxed start): the kinetic energy's decay
  rate over 0-1 s against the exact ``2 b = -16 pi^2 / Re``
  (``tests/data/taylor_green_2d_exact_Re100.csv``), and the largest deviation of ``E(t)`` from
  the exact, at 25 and 50 particles per period (``--full``: 100).
- ``mass``: particle count and total mass over a run, exactly conserved.
- ``stress``: the stability cases of ``stress.py`` (``--full`` adds the 20,000-step run).

Each case returns figures with the tolerance each is held to; ``--plot DIR`` writes PNGs.
"""
from __future__ import annotations

import math
import os
import time
import warnings

import numpy as np

from ..fluid.params import FluidParams
from ..simulation import Simulation, gravity_ramp
from ..world.parts import PROJECT, URDF_DIR

DATA = os.path.join(PROJECT, "tests", "data")
URDF = URDF_DIR
G = 9.81
CASES = ("hydrostatic", "still-water", "dam-break", "spheric2", "poiseuille", "couette",
         "taylor-green", "mass", "stress")
TOL_DENSITY = {"seed": None, "wcsph": 0.01, "dfsph": 0.002}
TOL_PRESSURE = {"seed": None, "wcsph": 0.02, "dfsph": 0.02}
TOL_FRONT = {"seed": None, "wcsph": 0.2, "dfsph": 0.2}
# SPHERIC test 2: mean of the four probes' RMS height errors over 0-4 s, m: a guard over what
# the method holds at 25 mm (measured 2026-12-25: dfsph 0.0337 with the walls' friction, 0.0358
# without; wcsph 0.0394 and 0.0377: docs/validation.md), not yet the 0.02 this case is meant
# to reach
TOL_SPHERIC2 = {"seed": None, "wcsph": 0.045, "dfsph": 0.040}
# the probes of SPHERIC test 2 (x, y), m, in the frame of scenes/spheric2.toml (Kleefsman's
# frame mirrored: x = 3.22 - x_K): H1, H2 and H3 on the dry side, H4 in the reservoir
PROBES = ((0.496, 0.5), (0.992, 0.5), (1.488, 0.5), (2.638, 0.5))
# channel flows: L2 error of the steady profile relative to its peak, at the finest resolution
TOL_CHANNEL = 0.02
# Taylor-Green vortex: relative error of the kinetic energy's decay rate
TOL_TAYLOR_GREEN = 0.05
# water at rest with physical viscosity only: rms speed after 2 s, m/s (issue 33's 0.03)
TOL_STILL = {"wcsph": 0.03, "dfsph": 0.03}
# the fluid of that case: alpha 0, laminar 1 mPa s; wcsph's density by the continuity (its
# walls' artificial viscosity derived, 0.5); dfsph's summed, with the same walls' viscosity,
# particle shifting and the warm start's share of 0.5 (measured 2026-12-25 at 9d572eb, rms at
# 2 s: 21.9 mm/s at 14.5 density iterations a step; no warm start 21.5 at 24.5, the default
# share 0.8 26.9, which feeds the noise more the smaller the step: 43.6 at half; 68 without
# the shifting)
STILL_FLUID = {"wcsph": {"density": "continuity"},
               "dfsph": {"wall_alpha": 0.5, "shifting": 2.0, "warm_start": 0.5}}


def read_csv(name):
    rows = []
    with open(os.path.join(DATA, name)) as f:
        head = None
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            if head is None:
                head = line.strip().split(",")
                continue
            rows.append([float(v) if v else math.nan for v in line.strip().split(",")])
    return head, np.array(rows)


def _tank_sim(preset, spacing, inner, depth, scale, **fluid):
    h = depth
    P = FluidParams.from_preset(preset, spacing=spacing, height=h, **fluid)
    lx, ly = inner
    sim = Simulation(P, [((0.0, 0.0, 0.0), (lx, ly, depth))],
                     domain=((-0.1, -0.1, -0.1), (lx + 0.1, ly + 0.1, 1.0)))
    sim.add_collider(os.path.join(URDF, "box_tank.urdf"), scale=scale)
    return sim


def hydrostatic(preset="wcsph", spacing=0.0125, depth=0.15, settle=1.0, ramp=0.4, average=0.2,
                width=0.25, **fluid):
    """Water at rest in a tank ``width`` square (0.25 m); bottom pressure against rho0 g H, the particles'
    pressure extrapolated to the floor and averaged over the last ``average`` seconds (a single
    instant is off by up to 8%: the pressure of water at rest in WCSPH carries acoustic noise).

    Gravity is ramped in over ``ramp`` seconds, 0.5 (sin((t/ramp - 0.5) pi) + 1), as in
    Adami, Hu & Adams 2012 (sec. 6) and PySPH's hydrostatic_tank, so the water settles
    without the acoustic sloshing of a sudden start."""
    t0 = time.perf_counter()
    sim = _tank_sim(preset, spacing, (width, width), depth, width, **fluid)
    g_full = sim.fluid.g.copy()
    n_layers = round(depth / spacing)
    H = n_layers * spacing  # volume-preserving depth
    P = sim.params
    errs, p_bot, slopes = [], [], []
    while sim.state.t < settle:
        sim.fluid.g[:] = gravity_ramp(sim.state.t, ramp) * g_full
        sim.step(settle - sim.state.t)
        if sim.state.t > settle - average:
            # a pressure sensor averages: every step of the last ``average`` seconds
            s = sim.state
            errs.append(sim.density_error()[0])
            inner = np.all((s.x[:, :2] > 2.5 * spacing) & (s.x[:, :2] < width - 2.5 * spacing),
                           axis=1)
            bottom = inner & (s.x[:, 2] < 1.5 * spacing)
            p_bot.append(np.mean(s.p[bottom] + P.rest_density * G * s.x[bottom, 2]))
            sel = inner & (s.x[:, 2] < H - P.h)
            if sel.sum() > 3:
                slopes.append(np.polyfit(H - s.x[sel, 2], s.p[sel], 1)[0])
    s = sim.state
    inner = np.all((s.x[:, :2] > 2.5 * spacing) & (s.x[:, :2] < width - 2.5 * spacing), axis=1)
    p_bottom = float(np.mean(p_bot))
    p_ref = P.rest_density * G * H
    slope = float(np.mean(slopes)) if slopes else math.nan
    rel = abs(p_bottom / p_ref - 1.0)
    mean_err = float(np.mean(errs))
    tol_p, tol_d = TOL_PRESSURE[preset], TOL_DENSITY[preset]
    passed = (tol_p is None or rel <= tol_p) and (tol_d is None or mean_err <= tol_d)
    sim.close()
    return {"case": "hydrostatic", "preset": preset, "metric": "bottom pressure / rho0 g H - 1",
            "value": rel, "tolerance": tol_p, "mean_density_error": mean_err,
            "density_tolerance": tol_d, "p_bottom": p_bottom, "p_ref": p_ref,
            "dp_ddepth": slope, "rho0_g": P.rest_density * G, "particles": s.n,
            "spacing": spacing, "wall_time": time.perf_counter() - t0,
            "passed": bool(passed), "profile": (H - s.x[inner, 2], s.p[inner])}


def still_tank(preset="wcsph", spacing=0.02):
    """Issue 33's tank of water at rest (``still_water``'s simulation, at t = 0): 0.4 m square,
    0.3 m deep, gravity ramped in over 0.5 s, alpha 0, laminar 1 mPa s, ``STILL_FLUID``."""
    with warnings.catch_warnings():  # dfsph warns of its alpha 0: this case measures it
        warnings.simplefilter("ignore", RuntimeWarning)
        sim = _tank_sim(preset, spacing, (0.4, 0.4), 0.3, 0.4, alpha=0.0,
                        viscosity_model="laminar", viscosity=1e-3, **STILL_FLUID[preset])
    sim.settle = 0.5
    return sim


def still_water(preset="wcsph", spacing=0.02, duration=2.0):
    """Issue 33's tank: 0.4 m square, water 0.3 m deep (6,000 particles at 20 mm), gravity
    ramped in over 0.5 s, alpha 0 and laminar viscosity (1 mPa s) only, the default
    (hydrostatic mirrored) walls (``STILL_FLUID``): the rms speed after ``duration``, which
    water at rest keeps small, and the particles escaped (none)."""
    t0 = time.perf_counter()
    sim = still_tank(preset, spacing)
    T, V = [], []
    while sim.state.t < duration - 1e-9:
        sim.step(duration - sim.state.t)
        T.append(sim.state.t)
        V.append(float(np.sqrt((sim.state.v ** 2).sum(1).mean())))
    rms, escaped, n = V[-1], sim.escaped, sim.state.n
    sim.close()
    tol = TOL_STILL.get(preset)
    return {"case": "still-water", "preset": preset, "metric": "rms speed after 2 s, m/s",
            "value": rms, "tolerance": tol, "escaped": escaped, "particles": n,
            "fluid": dict(STILL_FLUID[preset], alpha=0.0, viscosity_model="laminar"),
            "wall_time": time.perf_counter() - t0, "series": (np.array(T), np.array(V)),
            "passed": bool(tol is not None and rms <= tol and escaped == 0)}


def dam_break(preset="wcsph", spacing=0.012, a=0.12, t_max=3.2, **fluid):
    """Martin & Moyce square column in a narrow tank (scenes/dam_break.toml geometry)."""
    t0 = time.perf_counter()
    P = FluidParams.from_preset(preset, spacing=spacing, height=a, **fluid)
    sim = Simulation(P, [((0.0, 0.0, 0.0), (a, 0.12, a))],
                     domain=((-0.05, -0.05, -0.05), (0.65, 0.17, 0.5)))
    sim.add_collider(os.path.join(URDF, "dam_tank.urdf"))
    scale = math.sqrt(G / a)
    T, Z, Hh = [], [], []
    end = t_max / scale
    while True:
        s = sim.state
        near_floor = s.x[:, 2] < 2.0 * spacing
        front = float(np.max(s.x[near_floor, 0]) + 0.5 * spacing) if near_floor.any() else 0.0
        back = s.x[:, 0] < 1.5 * spacing
        height = float(np.max(s.x[back, 2]) + 0.5 * spacing) if back.any() else 0.0
        T.append(s.t * scale)
        Z.append(front / a)
        Hh.append(height / a)
        if s.t >= end - 1e-12:
            break
        sim.step(end - s.t)
    T, Z, Hh = map(np.array, (T, Z, Hh))
    _, ref = read_csv("martin_moyce_1952_square_n2_1_surge_front.csv")
    Tr, Zr = ref[:, 0], ref[:, 1]
    m = Tr <= 3.0
    rms = float(np.sqrt(np.mean((np.interp(Tr[m], T, Z) - Zr[m]) ** 2)))
    _, href = read_csv("martin_moyce_1952_square_n2_1_column_height.csv")
    mh = href[:, 0] <= min(3.0, T[-1])
    rms_h = float(np.sqrt(np.mean((np.interp(href[mh, 0], T, Hh) - href[mh, 1]) ** 2)))
    tol = TOL_FRONT[preset]
    res = {"case": "dam-break", "preset": preset, "metric": "front RMS error in Z (T <= 3)",
           "value": rms, "tolerance": tol, "height_rms": rms_h, "particles": sim.state.n,
           "spacing": spacing, "a": a, "steps": sim.state.steps,
           "mean_density_error": sim.density_error()[0],
           "wall_time": time.perf_counter() - t0,
           "passed": bool(tol is None or rms <= tol),
           "series": (T, Z, Hh), "reference": (Tr, Zr, href[:, 0], href[:, 1])}
    sim.close()
    return res


def probe_height(x, spacing, px, py):
    """The water height at a probe (px, py): the top of the water contiguous from the floor in
    a vertical column one spacing either side of the probe (``x`` (N, 3) positions, floor at
    z = 0), the top particle's centre plus half a spacing; spray above a gap of more than two
    spacings does not count, and a column whose lowest particle is over 1.5 spacings above the
    floor is dry (0)."""
    inside = (np.abs(x[:, 0] - px) < spacing) & (np.abs(x[:, 1] - py) < spacing)
    z = np.sort(x[inside, 2])
    if not len(z) or z[0] > 1.5 * spacing:
        return 0.0
    gaps = np.flatnonzero(np.diff(z) > 2.0 * spacing)
    top = z[gaps[0]] if len(gaps) else z[-1]
    return float(top + 0.5 * spacing)


def spheric2(preset="dfsph", spacing=0.025, t_max=4.0, every=0.02, **fluid):
    """SPHERIC test 2 (``scenes/spheric2.toml`` at ``spacing``): the heights at the four probes
    every ``every`` seconds up to ``t_max``, against the MARIN measurements; RMS per probe at
    the measurement times up to ``t_max`` and their mean (the metric)."""
    import dataclasses
    from ..io.config import load_scene
    t0 = time.perf_counter()
    scene = load_scene(os.path.join(PROJECT, "scenes", "spheric2.toml"))
    P = FluidParams.from_preset(preset, spacing=spacing, height=0.55, **fluid)
    sim = Simulation.from_scene(dataclasses.replace(scene, fluid=P))
    T, Hs = [], []
    while True:
        s = sim.state
        T.append(s.t)
        Hs.append([probe_height(s.x, spacing, px, py) for px, py in PROBES])
        if s.t >= t_max - 1e-9:
            break
        end = min(t_max, (round(s.t / every) + 1) * every)
        while sim.state.t < end - 1e-9:
            sim.step(end - sim.state.t)
    T, Hs = np.array(T), np.array(Hs)
    _, ref = read_csv("spheric_test2_marin_water_heights_subsample.csv")
    m = ref[:, 0] <= t_max + 1e-9
    Tr, Hr = ref[m, 0], ref[m, 1:5]
    rms = [float(np.sqrt(np.mean((np.interp(Tr, T, Hs[:, k]) - Hr[:, k]) ** 2)))
           for k in range(4)]
    tol = TOL_SPHERIC2[preset]
    value = float(np.mean(rms))
    res = {"case": "spheric2", "preset": preset, "metric": "mean probe height RMS, m",
           "value": value, "tolerance": tol, "rms": {f"H{k + 1}": rms[k] for k in range(4)},
           "particles": sim.state.n, "spacing": spacing, "steps": sim.state.steps,
           "escaped": sim.escaped, "wall_time": time.perf_counter() - t0,
           "passed": bool(tol is None or value <= tol),
           "series": (T, Hs), "reference": (Tr, Hr)}
    sim.close()
    return res


def _orders(spacings, errors):
    """Observed orders of convergence between successive resolutions,
    ``log(e_1 / e_2) / log(s_1 / s_2)``."""
    return [float(math.log(errors[k] / errors[k + 1]) / math.log(spacings[k] / spacings[k + 1]))
            if errors[k] > 0 and errors[k + 1] > 0 else math.nan
            for k in range(len(errors) - 1)]


def channel_profile(case="poiseuille", layers=20, preset="wcsph"):
    """One steady channel flow (``scenes/<case>.toml``) at ``layers`` particles across the gap
    W: (z / W at the layers' centres, u / V there, the reference u / V, the simulation). The
    scene is wcsph; ``preset = "dfsph"`` runs its fluid settings with dfsph's defaults and
    ``wall_pressure = "consistent"`` (with the mirrored walls dfsph's water between the plates
    gains energy until it runs away, at rest too: docs/validation.md, "Viscous flows")."""
    import dataclasses
    from ..io.config import load_scene
    with warnings.catch_warnings():  # alpha 0 warns of still water under gravity: none here
        warnings.simplefilter("ignore", RuntimeWarning)
        scene = load_scene(os.path.join(PROJECT, "scenes", f"{case}.toml"))
        W = scene.blocks[0].max[2] - scene.blocks[0].min[2]
        P = dataclasses.replace(scene.fluid, spacing=W / layers)
        if preset != P.preset:
            P = FluidParams.from_preset(
                preset, spacing=P.spacing, height=W, viscosity_model=P.viscosity_model,
                viscosity=P.viscosity, alpha=P.alpha, wall_slip=P.wall_slip,
                wall_pressure="consistent" if preset == "dfsph" else P.wall_pressure)
    V = 0.01  # the scenes' peak speed, m/s
    sim = Simulation.from_scene(dataclasses.replace(scene, fluid=P))
    while sim.state.t < scene.duration - 1e-9:
        sim.step(scene.duration - sim.state.t)
    s = sim.state
    k = np.clip(((s.x[:, 2] - scene.blocks[0].min[2]) / W * layers).astype(int), 0, layers - 1)
    u = np.bincount(k, s.v[:, 0], layers) / np.maximum(np.bincount(k, None, layers), 1) / V
    z = (np.arange(layers) + 0.5) / layers
    _, ref = read_csv("poiseuille_couette_steady_pysph.csv")
    col = 3 if case == "poiseuille" else 2
    u_ref = np.interp(z, ref[:, 0] / ref[-1, 0], ref[:, col] / np.max(ref[:, col]))
    return z, u, u_ref, sim


def channel(case="poiseuille", layers=(10, 20), preset="wcsph"):
    """Steady Poiseuille or Couette flow at each resolution of ``layers``: the L2 error of the
    profile relative to the peak (the metric: at the finest) and the observed orders."""
    t0 = time.perf_counter()
    errors, profiles, n, steps, escaped = [], [], 0, 0, 0
    for m in layers:
        z, u, u_ref, sim = channel_profile(case, m, preset)
        errors.append(float(np.sqrt(np.mean((u - u_ref) ** 2))))
        profiles.append((z, u))
        n, steps, escaped = sim.state.n, sim.state.steps, escaped + sim.escaped
        sim.close()
    value = errors[-1]
    return {"case": case, "preset": preset, "metric": "steady profile L2 / peak",
            "value": value, "tolerance": TOL_CHANNEL,
            "errors": {str(m): e for m, e in zip(layers, errors)},
            "order": _orders([1.0 / m for m in layers], errors), "particles": n,
            "steps": steps, "escaped": escaped, "wall_time": time.perf_counter() - t0,
            "passed": bool(value <= TOL_CHANNEL and escaped == 0),
            "series": profiles, "reference": (z, u_ref)}


# the Taylor-Green case's fluid (wcsph): the transport velocity at Adami et al.'s background
# pressure with the Wendland kernel (support 3 s); measured 2026-12-25: the decay rate within
# 1.0% / 0.03% at 25 / 50 per period; the cubic spline at 2 s 6.4% at 25, at 3 s 1.4% (its
# gradient pairs particles at that many neighbours: the relaxed density spread 1.5% against
# 0.3%); without the transport velocity 1.20x (relaxed), and 5.4x / 3.6x the exact rate with
# the cubic spline from the lattice
TAYLOR_GREEN_FLUID = {"wcsph": {"kernel": "wendland", "transport_velocity": 1.0}}
# its start: the lattice jittered by up to JITTER spacings (a fixed seed) and relaxed at rest
# for RELAX s, so that the vortex starts from an arrangement the transport velocity keeps (from
# the lattice itself, which the vortex shears into a glass, the rate is 1.19x the exact at 25
# per period, and with the cubic spline at 3 s the energy rose 4.5% above the exact at t = 0.2 s)
TAYLOR_GREEN_JITTER = 0.2
TAYLOR_GREEN_RELAX = 0.5


def relax_at_rest(sim, duration: float, jitter: float = 0.0, seed: int = 0):
    """Jitter the particles by up to ``jitter`` spacings on each axis (uniform, ``seed``) and
    step ``sim`` for ``duration`` s with the velocities zeroed after each step, so that the
    solver's own forces (and a transport velocity's background pressure) settle the
    arrangement; then time, step count and the Leapfrog's memory start again from zero (and a
    transport velocity's warning of a free surface, which the jitter's sparse spots raise).
    For periodic or closed domains (the jitter may put particles outside an open one)."""
    s, f = sim.state, sim.fluid
    if jitter > 0.0:
        rng = np.random.default_rng(seed)
        s.x += jitter * sim.params.spacing * rng.uniform(-1.0, 1.0, s.x.shape)
        f.wrap_positions()
        f.neighbors(rebuild=True)  # the jittered positions' lists
    with warnings.catch_warnings():  # a jittered lattice's sparse spots read as a surface's
        warnings.simplefilter("ignore", RuntimeWarning)
        while s.t < duration - 1e-12:
            sim.step(duration - s.t)
            s.v[:] = 0.0
    f.transport_warned = False
    f.dv_transport[:] = 0.0
    s.t, s.steps, s.dt_prev = 0.0, 0, 0.0  # step 0: the Leapfrog takes a_prev = a afresh


def taylor_green_decay(preset="wcsph", per_period=50, t_end=1.0, Re=100.0, **fluid):
    """The 2D Taylor-Green vortex, ``u = -U cos(2 pi x) sin(2 pi y)``, ``v = U sin(2 pi x)
    cos(2 pi y)`` (L = 1 m, U = 1 m/s, nu = U L / Re), in a slab periodic on all three axes
    (3 support radii thick), Morris viscosity, c0 = 10 U as PySPH's example, the preset's
    ``TAYLOR_GREEN_FLUID`` (wcsph: the transport velocity, Wendland), from a relaxed start
    (``relax_at_rest``, ``TAYLOR_GREEN_JITTER``): (t, E(t) / E(0), the fitted decay rate of
    E, the simulation). ``fluid``: other keys; with the continuity density the density starts
    as the Tait density of the vortex's pressure, ``p = -rho0 U^2 / 4 (cos(4 pi x) + cos(4 pi
    y))``."""
    U, L, rho0 = 1.0, 1.0, 1000.0
    dx = L / per_period
    keys = {**TAYLOR_GREEN_FLUID.get(preset, {}), **fluid}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        P = FluidParams.from_preset(preset, spacing=dx, height=L, viscosity_model="morris",
                                    viscosity=U * L / Re * rho0, alpha=0.0, sound_speed=10 * U,
                                    clamp_negative_pressure=False, **keys)
    lz = math.ceil(3.0 * P.h * (1.0 + P.neighbor_skin) / dx) * dx
    lo, hi = (0.0, 0.0, 0.0), (L, L, lz)
    sim = Simulation(P, [(lo, hi)], gravity=(0.0, 0.0, 0.0), domain=(lo, hi),
                     periodic=(True, True, True))
    relax_at_rest(sim, TAYLOR_GREEN_RELAX, TAYLOR_GREEN_JITTER, seed=per_period)
    x, y = sim.state.x[:, 0], sim.state.x[:, 1]
    k = 2.0 * math.pi / L
    sim.state.v[:, 0] = -U * np.cos(k * x) * np.sin(k * y)
    sim.state.v[:, 1] = U * np.sin(k * x) * np.cos(k * y)
    if P.density == "continuity":
        p = -rho0 * U * U / 4.0 * (np.cos(2.0 * k * x) + np.cos(2.0 * k * y))
        sim.state.rho[:] = rho0 * (1.0 + p / P.stiffness) ** (1.0 / P.gamma)
    e0 = float(np.mean(np.sum(sim.state.v ** 2, axis=1)))
    T, E = [0.0], [1.0]
    for t in np.linspace(0.1, t_end, 10):
        while sim.state.t < t - 1e-9:
            sim.step(t - sim.state.t)
        T.append(sim.state.t)
        E.append(float(np.mean(np.sum(sim.state.v ** 2, axis=1))) / e0)
    T, E = np.array(T), np.array(E)
    rate = float(np.polyfit(T, np.log(np.maximum(E, 1e-300)), 1)[0])
    return T, E, rate, sim


def taylor_green(preset="wcsph", resolutions=(25, 50), Re=100.0):
    """The Taylor-Green vortex's kinetic-energy decay rate against the exact ``-16 pi^2 / Re``
    at each resolution (particles per period); the metric is the finest's relative error. Also
    the largest relative deviation of ``E(t) / E(0)`` from ``exp(-16 pi^2 t / Re)`` over the
    run (``energy_errors``) and the observed orders of both."""
    t0 = time.perf_counter()
    exact = -16.0 * math.pi ** 2 / Re
    _, ref = read_csv("taylor_green_2d_exact_Re100.csv")
    errors, rates, series, n, steps, e_err = [], [], [], 0, 0, []
    for m in resolutions:
        T, E, rate, sim = taylor_green_decay(preset, m, Re=Re)
        rates.append(rate)
        errors.append(abs(rate / exact - 1.0))
        e_err.append(float(np.max(np.abs(E / np.exp(exact * T) - 1.0))))
        series.append((T, E))
        n, steps = sim.state.n, sim.state.steps
        sim.close()
    value = errors[-1]
    return {"case": "taylor-green", "preset": preset,
            "metric": "kinetic energy decay rate, relative error", "value": value,
            "tolerance": TOL_TAYLOR_GREEN, "rates": {str(m): r for m, r in zip(resolutions, rates)},
            "exact_rate": exact, "errors": {str(m): e for m, e in zip(resolutions, errors)},
            "order": _orders([1.0 / m for m in resolutions], errors),
            "energy_errors": {str(m): e for m, e in zip(resolutions, e_err)},
            "energy_order": _orders([1.0 / m for m in resolutions], e_err), "particles": n,
            "steps": steps, "wall_time": time.perf_counter() - t0,
            "passed": bool(value <= TOL_TAYLOR_GREEN), "series": series,
            "reference": (ref[:, 0], ref[:, 2] / ref[0, 2])}


def mass(preset="wcsph", duration=0.3):
    """Particle count and total mass over a collapsing column, exactly conserved."""
    sim = _tank_sim(preset, 0.025, (0.25, 0.25), 0.1, 0.25)
    n0, m0 = sim.state.n, sim.state.mass * sim.state.n
    ids_ok = True
    while sim.state.t < duration:
        sim.step(duration - sim.state.t)
        ids_ok &= sim.state.n == n0
    ids_ok &= bool(np.array_equal(np.sort(sim.state.ids), np.arange(n0)))
    m1 = sim.state.mass * sim.state.n
    sim.close()
    return {"case": "mass", "preset": preset, "metric": "relative change of total mass",
            "value": abs(m1 - m0) / m0, "tolerance": 0.0, "particles": n0,
            "escaped": sim.escaped, "passed": bool(ids_ok and m1 == m0 and sim.escaped == 0)}


def _plot(res, plot_dir):
    """The case's figure as ``plot_dir/<case>_<preset>.png`` (its path), or None for a case
    without one."""
    if res["case"] not in ("dam-break", "hydrostatic", "spheric2", "poiseuille", "couette",
                           "taylor-green", "still-water"):
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if res["case"] == "spheric2":
        T, Hs = res["series"]
        Tr, Hr = res["reference"]
        fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
        for k, ax in enumerate(axes.flat):
            ax.plot(Tr, Hr[:, k], "k.", ms=3, label="MARIN (Kleefsman et al. 2005)")
            ax.plot(T, Hs[:, k], label=f"{res['preset']}, {res['spacing'] * 1000:g} mm")
            ax.set_title(f"H{k + 1} at x = {PROBES[k][0]} m: RMS "
                         f"{res['rms'][f'H{k + 1}'] * 100:.1f} cm", fontsize=9)
            ax.set_ylabel("water height (m)")
        for ax in axes[1]:
            ax.set_xlabel("t (s)")
        axes[0, 0].legend(fontsize=8)
        fig.suptitle(f"SPHERIC test 2 ({res['preset']}): mean probe RMS "
                     f"{res['value'] * 100:.2f} cm", fontsize=10)
    elif res["case"] == "taylor-green":
        fig, (ax, dev) = plt.subplots(1, 2, figsize=(10, 4))
        a, b = res["reference"]
        t_end = max(T[-1] for T, _ in res["series"])
        ax.plot(a[a <= t_end + 1e-9], b[a <= t_end + 1e-9], "k-", label="exact")
        for (T, E), m in zip(res["series"], res["errors"]):
            label = f"{m} per period: rate error {res['errors'][m]:.2%}"
            ax.plot(T, E, ".-", ms=4, label=label)
            dev.plot(T, 100.0 * (E / np.exp(res["exact_rate"] * T) - 1.0), ".-", ms=4,
                     label=f"{m} per period")
        ax.set_yscale("log")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("E(t) / E(0)")
        ax.legend(fontsize=8)
        ax.set_title(f"Taylor-Green, Re = 100 ({res['preset']})", fontsize=9)
        dev.axhline(0.0, color="k", lw=0.8)
        dev.set_xlabel("t (s)")
        dev.set_ylabel("E / E_exact - 1 (%)")
        dev.legend(fontsize=8)
        dev.set_title("deviation from the exact decay", fontsize=9)
    elif res["case"] in ("poiseuille", "couette"):
        fig, ax = plt.subplots(figsize=(6, 4))
        for (a, b), m in zip(res["series"], res["errors"]):
            ax.plot(a, b, ".-", ms=4, label=f"{m} layers: error {res['errors'][m]:.3g}")
        a, b = res["reference"]
        ax.plot(a, b, "k-", label="exact")
        ax.set_xlabel("z / W")
        ax.set_ylabel("u / V")
        ax.set_title(f"{res['case']} ({res['preset']}): {res['metric']} = {res['value']:.3g}",
                     fontsize=9)
        ax.legend(fontsize=8)
    else:
        fig, ax = plt.subplots(figsize=(6, 4))
        if res["case"] == "dam-break":
            T, Z, Hh = res["series"]
            Tr, Zr, Th, Hr = res["reference"]
            ax.plot(T, Z, label=f"front Z, {res['preset']}")
            ax.plot(Tr, Zr, "o", label="Martin & Moyce 1952: front")
            ax.plot(T, Hh, label=f"height H, {res['preset']}")
            ax.plot(Th, Hr, "s", label="Martin & Moyce 1952: height")
            ax.set_xlabel("T = t sqrt(g/a)")
            ax.set_ylabel("Z = z/a,  H = h/a")
            ax.set_xlim(0, 3.5)
        elif res["case"] == "still-water":
            T, V = res["series"]
            ax.plot(T, 1000.0 * V, label=f"{res['preset']}, {res['fluid']}")
            ax.axhline(1000.0 * res["tolerance"], color="k", ls="--", label="tolerance")
            ax.axvline(0.5, color="0.6", ls=":", label="gravity ramped in")
            ax.set_xlabel("t (s)")
            ax.set_ylabel("rms speed (mm/s)")
            ax.legend(fontsize=7)
        else:
            d, p = res["profile"]
            ax.plot(d, p, ".", ms=2, label=f"SPH, {res['preset']}")
            dd = np.linspace(0, d.max(), 10)
            ax.plot(dd, res["rho0_g"] * dd, "k-", label="rho0 g depth")
            ax.set_xlabel("depth (m)")
            ax.set_ylabel("pressure (Pa)")
        ax.set_title(f"{res['case']} ({res['preset']}): {res['metric']} = {res['value']:.3g}")
        ax.legend(fontsize=8)
    path = os.path.join(plot_dir, f"{res['case']}_{res['preset']}.png")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_cases(cases, plot_dir=None, full=False, presets=None, echo=True):
    presets = presets or ["seed", "wcsph", "dfsph"]
    out = []
    for case in cases:
        if case == "stress":
            from .stress import run_stress
            rs = run_stress(presets, slow=full)
            for r in rs:
                out.append(r)
                if echo:
                    print(f"{r['case']:<20} {r['preset']:<6} {r['metric']:<34} "
                          f"{r['value']:10.4g} {'<= ' + format(r['tolerance'], 'g'):>10}  "
                          f"{'PASS' if r['passed'] else 'FAIL'}  escaped {r['escaped']}")
            continue
        for preset in presets:
            if case == "hydrostatic":
                r = hydrostatic(preset, spacing=0.00625 if full else 0.0125)
            elif case == "still-water":
                if preset == "seed":  # the report's method has no physical-viscosity walls
                    continue
                r = still_water(preset)
            elif case == "dam-break":
                r = dam_break(preset, spacing=0.006 if full else 0.012)
            elif case == "spheric2":
                if preset == "seed":  # 10-20% compressible: not a test of it
                    continue
                r = spheric2(preset, spacing=0.0125 if full else 0.025)
            elif case in ("poiseuille", "couette"):
                if preset == "seed":  # the report's method has no no-slip walls
                    continue
                r = channel(case, (10, 20, 40) if full else (10, 20), preset)
            elif case == "taylor-green":
                if preset != "wcsph":
                    continue
                r = taylor_green(preset, (25, 50, 100) if full else (25, 50))
            else:
                r = mass(preset)
            if plot_dir:
                r["plot"] = _plot(r, plot_dir)
            r.pop("series", None)
            r.pop("reference", None)
            r.pop("profile", None)
            out.append(r)
            if echo:
                tol = "reported" if r["tolerance"] is None else f"<= {r['tolerance']:g}"
                print(f"{r['case']:<12} {r['preset']:<6} {r['metric']:<34} {r['value']:10.4f} "
                      f"{tol:>10}  {'PASS' if r['passed'] else 'FAIL'}"
                      + (f"  density error {r['mean_density_error']:.3%}"
                         if "mean_density_error" in r else ""))
    return {"cases": out, "passed": all(r["passed"] for r in out)}
