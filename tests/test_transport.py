"""The transport velocity (``fluid.transport_velocity``, ``fluid/transport.py``; Adami, Hu &
Adams 2013): its pair sums, its walls, the Taylor-Green vortex it is for (issue 33.3), its
keys and its checkpoint.

Tolerances: the pair sums equal a brute-force evaluation of the module's formulas to 1e-12 of
their scale; momentum to 1e-12 of the sum of |m a|; the background acceleration of a lattice
vanishes to 1e-9 of one pair's; the Taylor-Green vortex's decay rate and energy within the
issue's 5% at 25 per period (measured 2026-12-25: 1.0% and 3.1%); the channel within the
issue's 2% and its first layer within 0.1 spacing of where the walls hold it without the
transport velocity.
"""
import math
import warnings

import numpy as np
import pytest

from sph_bullet import FluidParams, FluidSolver, FluidState, Simulation, sample_block
from sph_bullet.fluid.kernels import KERNEL_NAMES, accurate_dwdr
from sph_bullet.fluid.params import ConfigError
from sph_bullet.fluid.periodic import OPEN
from sph_bullet.fluid.transport import transport_forces


def _params(**kw):
    with warnings.catch_warnings():  # alpha 0 warns of still water under gravity: none here
        warnings.simplefilter("ignore", RuntimeWarning)
        return FluidParams.from_preset("wcsph", spacing=0.02, height=1.0, alpha=0.0,
                                       viscosity_model="morris", **kw)


def _pass(f, x, v, rho, dv_t, nbr, cnt, per=OPEN):
    """``transport_forces`` over the given lists: (a, a_b), a from zero."""
    P, W = f.params, f.walls
    a, a_b = np.zeros_like(x), np.zeros_like(x)
    transport_forces(x, v, rho, dv_t, nbr, cnt, P.rest_density * P.spacing ** 3, P.h,
                     KERNEL_NAMES[P.kernel], f.p_b, P.rest_density, W.ds, W.g, f.dphi, per,
                     a, a_b)
    return a, a_b


def test_the_pair_sums_are_the_formulas_and_conserve_momentum():
    """60 particles in a 0.06 m box, every pair listed: the background acceleration and the
    extra stress's against the module doc's sums evaluated pair by pair in numpy."""
    P = _params(transport_velocity=1.0)
    rng = np.random.default_rng(3)
    n = 60
    x = rng.uniform(0.0, 0.06, (n, 3))
    v = rng.normal(0.0, 0.3, (n, 3))
    dv_t = rng.normal(0.0, 0.01, (n, 3))
    rho = P.rest_density * rng.uniform(0.98, 1.02, n)
    f = FluidSolver(P, FluidState.from_positions(x, P.rest_density * P.spacing ** 3,
                                                 P.rest_density))
    nbr = np.tile(np.arange(n, dtype=np.int32), (n, 1))
    a, a_b = _pass(f, x, v, rho, dv_t, nbr, np.full(n, n, np.int32))
    m = P.rest_density * P.spacing ** 3
    r = x[:, None, :] - x[None, :, :]
    d = np.linalg.norm(r, axis=2)
    dw = np.vectorize(lambda q: accurate_dwdr(KERNEL_NAMES[P.kernel], q, P.h))(d)
    grad = np.where(d[..., None] > 0, dw[..., None] * r / np.where(d > 0, d, 1)[..., None], 0)
    q = m * (1 / rho[:, None] ** 2 + 1 / rho[None, :] ** 2)
    b_ref = -f.p_b * np.einsum("ij,ijk->ik", q, grad)
    s_i = rho[:, None] * np.einsum("ik,ijk->ij", dv_t, grad)  # rho_i (dv_i . grad W_ij)
    s_j = rho[None, :] * np.einsum("jk,ijk->ij", dv_t, grad)
    a_ref = 0.5 * np.einsum("ij,ij,ik->ik", q, s_i, v) + 0.5 * np.einsum("ij,ij,jk->ik", q, s_j, v)
    assert np.abs(a_b - b_ref).max() < 1e-12 * np.abs(b_ref).max()
    assert np.abs(a - a_ref).max() < 1e-12 * np.abs(a_ref).max()
    for acc in (a, a_b):  # equal masses: the accelerations sum to zero
        assert np.abs(acc.sum(axis=0)).max() < 1e-12 * np.abs(acc).sum()


def test_the_background_pressure_vanishes_on_a_lattice_and_pushes_from_crowding():
    """A periodic lattice: no background acceleration; one particle moved 0.2 spacing towards
    its +x neighbour is pushed back (-x), the neighbour on (+x)."""
    P = _params(transport_velocity=1.0)
    lo, hi = (0.0, 0.0, 0.0), (0.2, 0.2, 0.2)
    sim = Simulation(P, [(lo, hi)], gravity=(0.0, 0.0, 0.0), domain=(lo, hi),
                     periodic=(True, True, True))
    f, s = sim.fluid, sim.state
    f.neighbors(rebuild=True)
    f.density()
    # one nearest pair's term: p_b m 2/rho0^2 |W'(s)|
    one = f.p_b * 2.0 * P.spacing ** 3 / P.rest_density * abs(
        accurate_dwdr(KERNEL_NAMES[P.kernel], P.spacing, P.h))
    _, a_b = _pass(f, s.x, s.v, s.rho, np.zeros_like(s.x), f.grid.nbr, f.grid.cnt, f.grid.per)
    assert np.abs(a_b).max() < 1e-9 * one
    i = int(np.argmin(np.linalg.norm(s.x - 0.1, axis=1)))
    j = int(np.argmin(np.linalg.norm(s.x - (s.x[i] + [P.spacing, 0, 0]), axis=1)))
    s.x[i, 0] += 0.2 * P.spacing
    ids = s.ids[i], s.ids[j]
    f.neighbors(rebuild=True)  # reorders the particles
    i, j = (int(np.flatnonzero(s.ids == k)[0]) for k in ids)
    f.density()
    _, a_b = _pass(f, s.x, s.v, s.rho, np.zeros_like(s.x), f.grid.nbr, f.grid.cnt, f.grid.per)
    assert a_b[i, 0] < -0.01 * one and a_b[j, 0] > 0.01 * one
    sim.close()


def test_the_taylor_green_vortex_decays_at_its_exact_rate():
    """Issue 33.3 at 25 particles per period (``validate taylor-green``'s coarser run): the
    kinetic energy's decay rate within 5% of -16 pi^2 / Re and E(t) within 5% of the exact
    throughout (measured 2026-12-25: 1.0% and 3.1%; 1.20x the rate without the transport
    velocity from the same start)."""
    from sph_bullet.tools.validate import taylor_green
    r = taylor_green("wcsph", (25,))
    assert r["passed"] and r["value"] < 0.05, r["value"]
    assert r["energy_errors"]["25"] < 0.05, r["energy_errors"]


def test_the_walls_hold_the_background_pressure_in_a_channel():
    """The Poiseuille channel (``scenes/poiseuille.toml``, 10 layers) with the transport
    velocity: the profile within the issue's 2% and the first layer where the walls put it
    without (s/2 from the plate, within 0.1 s). The walls' term of the background pressure
    is what holds it: without it the error was 25% and the layer sat at s/4 (2026-12-25)."""
    import dataclasses
    import os
    from sph_bullet.io.config import load_scene
    from sph_bullet.tools.validate import PROJECT, read_csv
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        scene = load_scene(os.path.join(PROJECT, "scenes", "poiseuille.toml"))
        P = dataclasses.replace(scene.fluid, spacing=0.01, transport_velocity=1.0)
    sim = Simulation.from_scene(dataclasses.replace(scene, fluid=P))
    assert sim.fluid.p_b == pytest.approx(P.rest_density * P.c0 ** 2)
    sim.run(scene.duration)
    s = sim.state
    k = np.clip((s.x[:, 2] / 0.1 * 10).astype(int), 0, 9)
    u = np.bincount(k, s.v[:, 0], 10) / np.bincount(k, None, 10) / 0.01
    z = (np.arange(10) + 0.5) / 10
    _, ref = read_csv("poiseuille_couette_steady_pysph.csv")
    u_ref = np.interp(z, ref[:, 0] / ref[-1, 0], ref[:, 3] / ref[:, 3].max())
    assert np.sqrt(np.mean((u - u_ref) ** 2)) < 0.02
    assert sim.escaped == 0
    assert abs(s.x[:, 2].min() - 0.005) < 0.001 and abs(s.x[:, 2].max() - 0.095) < 0.001
    sim.close()


@pytest.mark.parametrize("kw,match", [
    (dict(preset="dfsph", transport_velocity=1.0), "for the wcsph preset"),
    (dict(density="continuity", transport_velocity=1.0), "with the summation density"),
    (dict(transport_velocity=-1.0), r"must lie in \[0, 10\]"),
    (dict(transport_velocity=float("nan")), r"must lie in \[0, 10\]"),
    (dict(transport_velocity=True), r"must lie in \[0, 10\]"),
])
def test_bad_transport_velocity_keys(kw, match):
    with pytest.raises(ConfigError, match="fluid.transport_velocity: .*" + match):
        FluidParams.from_preset(kw.pop("preset", "wcsph"), **kw)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_scene_file_sets_the_transport_velocity_and_a_checkpoint_keeps_it(tmp_path):
    """``[fluid] transport_velocity`` from a scene file: the solver's background pressure is
    rho0 c0^2 times it, the particles move otherwise than without it, and a run resumed from
    a checkpoint (which keeps v~ - v) reproduces the uninterrupted one bit for bit."""
    from sph_bullet.io import checkpoint
    from sph_bullet.io.config import load_scene
    xs = []
    for tv in (0.0, 1.0):
        p = tmp_path / f"s{tv:g}.toml"
        p.write_text(f"""name = "periodic box"
duration = 0.05
gravity = [0.0, 0.0, 0.0]
[domain]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
periodic = [true, true, true]
[fluid]
spacing = 0.025
alpha = 0.0
viscosity_model = "morris"
transport_velocity = {tv}
[[fluid.block]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
""")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            scene = load_scene(str(p))
        assert scene.fluid.transport_velocity == tv
        runs = []
        for resume in (False, True):
            sim = Simulation.from_scene(scene)
            assert sim.fluid.p_b == pytest.approx(tv * 1000.0 * sim.params.c0 ** 2)
            sim.state.x += 0.1 * 0.025 * np.random.default_rng(2).uniform(-1, 1, sim.state.x.shape)
            sim.state.v[:] = np.random.default_rng(3).normal(0.0, 0.05, sim.state.v.shape)
            for _ in range(5):
                sim.step()
            if resume:
                path = checkpoint.save(str(tmp_path / "c.npz"), sim)
                sim.close()
                sim = Simulation.from_scene(scene)
                checkpoint.restore(path, sim)
            for _ in range(5):
                sim.step()
            runs.append(sim.state.x[np.argsort(sim.state.ids)].copy())
            sim.close()
        np.testing.assert_array_equal(runs[0], runs[1])
        xs.append(runs[0])
    assert np.abs(xs[1] - xs[0]).max() > 1e-6


def test_a_free_surface_warns_and_its_particles_are_not_pushed_out():
    """The transport velocity in a tank with a free surface (issue 33's tank at 20 mm, its
    first second): a warning names the key, and the free surface's particles, which the
    background pressure would push out (1,472 of 6,000 escaped by 1.5 s without the ramp,
    640 by 0.5 s), stay in the tank (measured 2026-12-25: none escaped)."""
    from sph_bullet.tools.validate import _tank_sim
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sim = _tank_sim("wcsph", 0.02, (0.4, 0.4), 0.3, 0.4, transport_velocity=1.0)
    sim.settle = 0.5
    with pytest.warns(RuntimeWarning, match="fluid.transport_velocity: .* free surface"):
        sim.run(1.0)
    assert sim.escaped == 0 and sim.fluid.transport_warned
    sim.close()
