"""Periodic domains (``fluid/periodic.py``, ``[domain] periodic``) and the channel flows and
viscosity that use them."""
import math
import warnings

import numpy as np
import pytest

from sph_bullet import FluidParams, FluidSolver, FluidState, Simulation, sample_block
from sph_bullet.fluid.neighbors import HashGrid
from sph_bullet.fluid.params import ConfigError
from sph_bullet.fluid.periodic import brute_force_periodic, period, wrap
from sph_bullet.io.config import load_scene


def _params(preset, spacing, **kw):
    with warnings.catch_warnings():  # alpha 0 warns of still water under gravity: none here
        warnings.simplefilter("ignore", RuntimeWarning)
        return FluidParams.from_preset(preset, spacing=spacing, height=1.0, **kw)


def _vortex(x, k=2.0 * math.pi):
    """A Taylor-Green field of wavelength 2 pi / k in x and y (divergence-free)."""
    return np.stack([-np.cos(k * x[:, 0]) * np.sin(k * x[:, 1]),
                     np.sin(k * x[:, 0]) * np.cos(k * x[:, 1]), 0.0 * x[:, 0]], axis=1)


@pytest.mark.parametrize("flags", [(True, False, False), (False, True, True),
                                   (True, True, True)])
def test_periodic_lists_equal_the_nearest_image_brute_force(flags):
    """The wrapped-cell hash lists are exactly the pairs within h of each particle's nearest
    image (random particles, periods of 3 to 10 support radii, one of 3.06 h: m = 3 cells)."""
    rng = np.random.default_rng(3)
    lo, hi, h = np.array([0.0, -0.1, 0.2]), np.array([0.37, 0.1, 0.31]), 0.036
    x = lo + rng.random((3000, 3)) * (hi - lo)
    per = period(lo, hi, flags, h)
    grid = HashGrid(len(x), h, 256)
    grid.set_period(lo, per)
    grid.spatial_order(x)
    grid.build(x, dense=True, half=True)  # a periodic grid gives full lists whatever is asked
    assert not grid.half
    nbr, cnt = np.zeros((len(x), 256), np.int64), np.zeros(len(x), np.int64)
    brute_force_periodic(x, h, per, nbr, cnt)
    across = 0
    for i in range(len(x)):
        assert sorted(grid.nbr[i, :grid.cnt[i]].tolist()) == nbr[i, :cnt[i]].tolist()
        across += int(np.any(np.abs(x[nbr[i, :cnt[i]]] - x[i]) > h))
    assert across > 100  # many lists reach across a periodic face


def test_period_needs_three_support_radii():
    with pytest.raises(ValueError, match="periodic axis y"):
        period((0, 0, 0), (1, 0.05, 1), (False, True, False), 0.02)
    assert period((0, 0, 0), (1, 1, 1), (True, False, False), 0.02)[:4] == (1.0, 0, 0, 1.0)


@pytest.mark.parametrize("preset,model", [("wcsph", "morris"), ("wcsph", "laminar"),
                                          ("dfsph", "morris"), ("dfsph", "artificial"),
                                          ("seed", "kelager")])
def test_periodic_step_equals_the_tiled_open_domain(preset, model):
    """One step of a box periodic on all axes equals, to round-off, the centre copy of 27
    copies of it in an open domain, whose centre copy's neighbourhood is the periodic one:
    every pair pass (density, pressure, viscosity, DFSPH's solves) sees across the faces as
    through the copies. Tolerance 1e-9 of each quantity's scale: the sums' order differs."""
    dx, L = 0.05, np.array([0.4, 0.4, 0.35])
    kw = dict(viscosity_model=model, alpha=0.0 if model != "artificial" else 0.1)
    if preset != "seed":
        kw.update(viscosity=10.0, sound_speed=10.0)
    P = _params(preset, dx, **kw)
    x = sample_block((0, 0, 0), L, dx)
    m = P.rest_density * dx ** 3
    s1 = FluidState.from_positions(x.copy(), m, P.rest_density, v=_vortex(x, 2 * math.pi / 0.4))
    f1 = FluidSolver(P, s1, (0, 0, -9.81), domain=((0, 0, 0), L), periodic=(True, True, True))
    shifts = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)])
    X = np.concatenate([x + s * L for s in shifts])
    s2 = FluidState.from_positions(X.copy(), m, P.rest_density, v=_vortex(X, 2 * math.pi / 0.4))
    f2 = FluidSolver(P, s2, (0, 0, -9.81))
    f1.step(1e-3)
    f2.step(1e-3)
    o1 = np.argsort(s1.ids)
    o2 = np.argsort(s2.ids)[13 * len(x):14 * len(x)]  # the centre copy (shift 0, 0, 0)
    for name in ("rho", "p", "v", "a"):
        a1, a2 = getattr(s1, name)[o1], getattr(s2, name)[o2]
        scale = max(float(np.abs(a2).max()), 1.0)
        assert np.abs(a1 - a2).max() < 1e-9 * scale, name
    d = s1.x[o1] - s2.x[o2]
    assert np.abs(d - np.rint(d / L) * L).max() < 1e-12


def test_a_particle_crossing_a_face_keeps_its_velocity_and_neighbours():
    """A lattice moving at 0.7 m/s through a box periodic in x: every particle crosses the
    face x = 0.4 at least once in 1.2 s, keeps its velocity (to 1e-9 m/s: the lattice has
    no relative motion) and its 27 neighbours (the full count at h = 2 s), stays in the
    domain, and none counts as escaped. The kept lists (wcsph's skin) hold across the face:
    a wrapped particle has moved its step, not the period, so most steps keep the lists."""
    P = _params("wcsph", 0.05, viscosity_model="morris", viscosity=1.0, alpha=0.0)
    lo, hi = (0.0, 0.0, 0.0), (0.4, 0.4, 0.35)
    sim = Simulation(P, [(lo, hi, (0.7, 0.0, 0.0))], gravity=(0.0, 0.0, 0.0), domain=(lo, hi),
                     periodic=(True, True, True))
    x0 = sim.state.x[np.argsort(sim.state.ids)].copy()
    sim.run(1.2)
    s = sim.state
    assert np.abs(s.v - [0.7, 0.0, 0.0]).max() < 1e-9
    assert np.all(s.x >= lo) and np.all(s.x < hi)
    assert sim.escaped == 0 and s.n == len(x0)
    assert sim.fluid.kept > 5 * sim.fluid.builds, (sim.fluid.kept, sim.fluid.builds)
    moved = s.x[np.argsort(s.ids)] - x0
    assert np.allclose(np.mod(moved[:, 0] - 0.7 * s.t + 0.2, 0.4) - 0.2, 0.0, atol=1e-9)
    sim.fluid.neighbors(rebuild=True)
    G, per, h = sim.fluid.grid, np.array([0.4, 0.4, 0.35]), P.h
    for i in range(s.n):  # the 27 lattice neighbours within 0.99 h (nearest images)
        d = s.x[G.nbr[i, :G.cnt[i]]] - s.x[i]
        d -= np.rint(d / per) * per
        assert int(np.sum(np.einsum("ij,ij->i", d, d) < (0.99 * h) ** 2)) == 27


@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_periodic_box_conserves_mass_and_momentum(preset):
    """Random velocities (0.1 m/s) in a box periodic on all axes, no gravity, 0.3 s: no
    particle made, lost or escaped, and the total momentum unchanged to round-off (1e-12 of
    the sum of |m v|: every pair force is antisymmetric, across the faces too)."""
    P = _params(preset, 0.025, viscosity_model="morris", viscosity=0.05, alpha=0.0,
                sound_speed=5.0)
    lo, hi = (0.0, 0.0, 0.0), (0.2, 0.2, 0.2)
    sim = Simulation(P, [(lo, hi)], gravity=(0.0, 0.0, 0.0), domain=(lo, hi),
                     periodic=(True, True, True))
    rng = np.random.default_rng(1)
    sim.state.v[:] = rng.normal(0.0, 0.1, sim.state.v.shape)
    p0, scale, n0 = sim.state.v.sum(axis=0), np.abs(sim.state.v).sum(), sim.state.n
    sim.run(0.3)
    s = sim.state
    assert s.n == n0 and sim.escaped == 0
    assert np.array_equal(np.sort(s.ids), np.arange(n0))
    assert np.abs(s.v.sum(axis=0) - p0).max() < 1e-12 * scale
    assert 0.98 < s.rho.mean() / P.rest_density < 1.02


def test_wrap_puts_positions_back_in_the_domain():
    x = np.array([[-0.01, 0.5, 2.0], [1.0, -3.25, 0.0], [0.25, 0.5, 0.5]])
    wrap(x, np.zeros(3), period((0, 0, 0), (1, 1, 1), (True, True, False), 0.1))
    assert np.allclose(x, [[0.99, 0.5, 2.0], [0.0, 0.75, 0.0], [0.25, 0.5, 0.5]])


def _scene(tmp_path, periodic, domain_max="[0.4, 0.4, 0.4]"):
    p = tmp_path / "s.toml"
    p.write_text(f"""
[domain]
min = [0.0, 0.0, 0.0]
max = {domain_max}
periodic = {periodic}
[fluid]
spacing = 0.05
[[fluid.block]]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.2]
""")
    return str(p)


def test_scene_periodic_key_and_its_errors(tmp_path):
    assert load_scene(_scene(tmp_path, "[true, false, true]")).periodic == (True, False, True)
    with pytest.raises(ConfigError, match="domain.periodic: must be a list of 3 booleans"):
        load_scene(_scene(tmp_path, "[true, false]"))
    with pytest.raises(ConfigError, match="domain.periodic: must be a list of 3 booleans"):
        load_scene(_scene(tmp_path, "[1, 0, 0]"))
    with pytest.raises(ConfigError, match="periodic axis z spans 0.2 m, under 3 support"):
        load_scene(_scene(tmp_path, "[false, false, true]", "[0.4, 0.4, 0.2]"))


def test_morris_viscosity_is_the_laplacian_on_the_lattice():
    """The pair viscosity on a lattice (h = 2 s) for a Taylor-Green field, periodic box, p = 0:
    the Morris form gives nu lap v within 3% (the lattice sum at kh -> 0: 1.02; here 1.010),
    the laminar (Monaghan) form 1.47 of it (its lattice sum: 1.48): the figures the docs give
    for choosing it."""
    ratios = {}
    for model in ("morris", "laminar"):
        P = _params("wcsph", 0.02, viscosity_model=model, viscosity=10.0, alpha=0.0,
                    sound_speed=10.0)
        lz = math.ceil(3 * P.h * (1 + P.neighbor_skin) / 0.02) * 0.02
        x = sample_block((0, 0, 0), (1.0, 1.0, lz), 0.02)
        s = FluidState.from_positions(x, P.rest_density * 0.02 ** 3, P.rest_density,
                                      v=_vortex(x))
        f = FluidSolver(P, s, (0, 0, 0), domain=((0, 0, 0), (1.0, 1.0, lz)),
                        periodic=(True, True, True))
        f.step(1e-9)
        exact = -8.0 * math.pi ** 2 * 0.01 * s.v  # nu lap v = -2 k^2 nu v
        ratios[model] = float((s.a * exact).sum() / (exact * exact).sum())
    assert abs(ratios["morris"] - 1.0) < 0.03
    assert 1.4 < ratios["laminar"] < 1.55


@pytest.mark.parametrize("case", ["poiseuille", "couette"])
def test_channel_flow_profile_and_convergence(case):
    """Steady Poiseuille and Couette flow between no-slip plates (scenes/<case>.toml, wcsph,
    Morris viscosity, periodic along the flow): the profile's L2 error relative to the peak
    within 2% at 10 and 20 layers across (measured 2026-12-22: Poiseuille 0.90% and 0.17%,
    Couette 0.12% and 0.10%), the finer no worse than the coarser (within 0.1% of the peak),
    nothing escaped."""
    from sph_bullet.tools.validate import channel
    r = channel(case, (10, 20))
    e10, e20 = r["errors"]["10"], r["errors"]["20"]
    assert e10 < 0.02 and e20 < 0.02, r["errors"]
    assert e20 <= e10 + 1e-3
    assert r["escaped"] == 0 and r["passed"]


@pytest.mark.slow
def test_taylor_green_decay_rate_within_5_percent():
    """The aim of issue 33: the kinetic energy's decay rate within 5% of -16 pi^2 / Re at
    Re = 100, at 25 and 50 particles per period (wcsph with the transport velocity, from a
    relaxed start; measured 2026-12-25: 1.0% and 0.03%, E(t) within 3.1% and 1.2% of the
    exact), the finer no worse in either."""
    from sph_bullet.tools.validate import taylor_green
    r = taylor_green("wcsph", (25, 50))
    assert r["passed"] and r["errors"]["50"] <= 0.05, r["errors"]
    assert r["errors"]["50"] <= r["errors"]["25"], r["errors"]
    assert r["energy_errors"]["50"] <= min(0.05, r["energy_errors"]["25"]), r["energy_errors"]


def test_a_scene_without_gravity_does_not_warn_of_still_water():
    """alpha 0 warns of water at rest under gravity boiling (``FluidParams``); a scene without
    gravity (the Couette channel) has none, so its load is silent."""
    import os
    from sph_bullet.world.parts import PROJECT
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = load_scene(os.path.join(PROJECT, "scenes", "couette.toml"))
    assert scene.fluid.alpha == 0.0 and scene.gravity == (0.0, 0.0, 0.0)
