"""Physics of the fluid core: conservation, free fall, rest density, thread independence."""
import numba
import numpy as np
import pytest

from sph_bullet import FluidParams, FluidSolver, FluidState, sample_block
from sph_bullet.fluid.params import ConfigError
from sph_bullet.fluid.density import DENSITY_KERNEL, summation_density
from sph_bullet.fluid.forces import VISC_MODEL, force_pass, seed_forces
from sph_bullet.fluid.kernels import KERNEL_NAMES
from sph_bullet.fluid.periodic import OPEN

S = 0.02


def _solver(preset, lo=(0, 0, 0), hi=(0.2, 0.2, 0.2), jitter=0.0, seed=0, **kw):
    P = FluidParams.from_preset(preset, spacing=S, height=0.5, **kw)
    x = sample_block(lo, hi, S)
    rng = np.random.default_rng(seed)
    x = x + jitter * S * rng.uniform(-1, 1, x.shape)
    st = FluidState.from_positions(x, P.rest_density * S**3, P.rest_density)
    return FluidSolver(P, st)


def _random_cloud(preset, seed=0):
    f = _solver(preset, jitter=0.3, seed=seed)
    rng = np.random.default_rng(seed + 1)
    f.state.v[:] = rng.normal(0, 0.5, f.state.v.shape)
    f.half_pairs = False  # the full lists the full-list kernels below read
    f.neighbors()
    s, P = f.state, f.params
    summation_density(s.x, f.grid.nbr, f.grid.cnt, s.mass, P.h, DENSITY_KERNEL[P.kernel],
                      P.rest_density, f.walls.d, f.phi, OPEN, s.rho)
    s.p[:] = rng.uniform(-50, 500, s.n)  # arbitrary pressures: the symmetry must not care
    return f


@pytest.mark.parametrize("preset,visc", [("seed", "kelager"), ("wcsph", "artificial"),
                                         ("wcsph", "laminar"), ("wcsph", "kelager")])
def test_pairwise_forces_conserve_momentum(preset, visc):
    f = _random_cloud(preset)
    s, P, g0 = f.state, f.params, np.zeros(3)
    a = np.zeros_like(s.x)
    if preset == "seed":
        seed_forces(s.x, s.v, s.rho, s.p, f.grid.nbr, f.grid.cnt, s.mass, P.h, 1e-3, 0.0,
                    7.0, 0.0, g0, P.rest_density, f.walls.d, f.walls.n, f.dphi, OPEN, a, f.dv)
    else:
        force_pass(KERNEL_NAMES[P.kernel], VISC_MODEL[visc], False)(
            s.x, s.v, s.rho, s.p, f.grid.nbr, f.grid.cnt, s.mass, P.h, 0.1, P.c0, 1e-3, 0.0,
            7.0, g0, P.rest_density, f.walls.d, f.walls.n, f.dphi_p, OPEN, a, np.empty(s.n))
    total = (s.mass * a).sum(axis=0)
    scale = np.abs(s.mass * a).sum()
    assert scale > 0
    # antisymmetric pair terms: the sum cancels to round-off (1e-10 relative)
    assert np.all(np.abs(total) <= 1e-10 * scale)


@pytest.mark.parametrize("kernel,visc", [("wendland", "artificial"), ("cubic", "laminar")])
def test_force_pass_is_compiled_for_the_kernel_and_viscosity_model(kernel, visc):
    """``force_pass`` picks the pass compiled for the scene's kernel and viscosity model (both
    constants of the compiled code, CONSTANT_MODELS): its accelerations are the pair sum in
    NumPy with that kernel and model, and the other kernel's pass gives others."""
    from sph_bullet.fluid.kernels import cubic_dwdr, wendland_dwdr
    f = _random_cloud("wcsph")
    s, P, g0 = f.state, f.params, np.zeros(3)
    m, h, nu = s.mass, P.h, 1e-3
    kind, model = KERNEL_NAMES[kernel], VISC_MODEL[visc]

    def run(k):
        a = np.zeros_like(s.x)
        force_pass(k, model, False)(s.x, s.v, s.rho, s.p, f.grid.nbr, f.grid.cnt, m, h, 0.1,
                                    P.c0, nu, 0.0, 7.0, g0, P.rest_density, f.walls.d,
                                    f.walls.n, f.dphi_p, OPEN, a, np.empty(s.n))
        return a

    dwdr = np.vectorize(wendland_dwdr if kernel == "wendland" else cubic_dwdr)
    hs = 0.5 * h
    av = 2.0 * m * 0.1 * P.c0 * hs if visc == "artificial" else 0.0
    lam = 20.0 * nu * m if visc == "laminar" else 0.0
    ref = np.zeros_like(s.x)
    for i in range(0, s.n, max(1, s.n // 60)):
        js = f.grid.nbr[i, :f.grid.cnt[i]]
        js = js[js != i]
        rv = s.x[i] - s.x[js]
        r2 = (rv * rv).sum(1)
        r = np.sqrt(r2)
        vr = ((s.v[i] - s.v[js]) * rv).sum(1)
        rj = s.rho[js]
        c = dwdr(r, h) / r * (-m * (s.p[i] / s.rho[i] ** 2 + s.p[js] / rj ** 2)
                              + (av * np.minimum(vr, 0.0) + lam * vr)
                              / ((r2 + 0.01 * hs * hs) * (s.rho[i] + rj)))
        ref[i] = (c[:, None] * rv).sum(0)
    rows = np.arange(0, s.n, max(1, s.n // 60))
    a = run(kind)
    scale = np.abs(ref[rows]).max()
    assert scale > 0
    assert np.abs(a[rows] - ref[rows]).max() < 1e-9 * scale
    other = run(KERNEL_NAMES["cubic" if kernel == "wendland" else "wendland"])
    assert np.abs(other[rows] - ref[rows]).max() > 0.05 * scale


@pytest.mark.parametrize("preset", ["seed", "wcsph", "dfsph"])
def test_direct_params_take_the_preset_defaults(preset):
    """``FluidParams(preset=...)`` equals ``from_preset``: every key left out takes the
    preset's value (before, the direct constructor kept the wcsph-like field defaults, e.g.
    contact_distance 1.0 where wcsph and dfsph use 0.5, and failed outright for seed)."""
    assert FluidParams(preset=preset) == FluidParams.from_preset(preset)
    assert (FluidParams(preset=preset, spacing=0.01, alpha=0.3)
            == FluidParams.from_preset(preset, spacing=0.01, alpha=0.3))
    for key, value in FluidParams.defaults(preset).items():
        assert getattr(FluidParams(preset=preset), key) == value, key
    assert FluidParams(preset=preset, **{"contact_distance": None}).contact_distance == (
        FluidParams.defaults(preset)["contact_distance"])
    assert FluidParams().preset == "wcsph" and FluidParams().neighbor_skin == 0.1


@pytest.mark.parametrize("kw", [{"alpha": 0.0}, {"alpha": 0.04},
                                {"viscosity_model": "laminar", "viscosity": 0.05}])
@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_too_little_artificial_viscosity_warns(preset, kw):
    """Water at rest boils below alpha 0.05 (FluidParams.alpha): the user is told, once per
    parameter set, naming the key; the presets' own values and the seed stay silent."""
    key = next(iter(kw))
    with pytest.warns(RuntimeWarning, match=f"fluid.{key}: .*alpha >= 0.05"):
        FluidParams.from_preset(preset, **kw)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FluidParams.from_preset(preset)
        FluidParams.from_preset(preset, alpha=0.05)
        FluidParams.from_preset("seed")
        # wcsph's consistent walls keep such water at rest (tests/test_stress.py)
        FluidParams.from_preset("wcsph", wall_pressure="consistent", **kw)
    with pytest.raises(ConfigError, match="fluid.wall_pressure: must be one of"):
        FluidParams.from_preset(preset, wall_pressure="ghost")
    with pytest.raises(ConfigError, match="fluid.wall_slip: must be one of"):
        FluidParams.from_preset(preset, wall_slip="sticky")
    if preset == "dfsph":
        with pytest.warns(RuntimeWarning, match=f"fluid.{key}"):
            FluidParams.from_preset(preset, wall_pressure="consistent", **kw)


@pytest.mark.parametrize("integrator", ["leapfrog", "euler"])
def test_isolated_particle_free_fall(integrator):
    P = FluidParams.from_preset("wcsph", spacing=S, integrator=integrator, dt=1e-3)
    st = FluidState.from_positions([[0.0, 0.0, 1.0]], 1.0, P.rest_density, v=[0.3, 0.0, 0.0])
    f = FluidSolver(P, st, gravity=(0, 0, -9.81))
    n, dt = 500, 1e-3
    for _ in range(n):
        f.step(dt)
    t = n * dt
    z_exact = 1.0 - 0.5 * 9.81 * t * t
    assert st.x[0, 0] == pytest.approx(0.3 * t, rel=1e-12)
    if integrator == "leapfrog":
        # velocity Verlet integrates constant acceleration exactly: round-off only
        assert abs(st.x[0, 2] - z_exact) < 1e-12
        assert abs(st.v[0, 2] + 9.81 * t) < 1e-12
    else:
        # symplectic Euler: z error = g t dt / 2
        assert abs(st.x[0, 2] - z_exact) == pytest.approx(0.5 * 9.81 * t * dt, rel=1e-6)


@pytest.mark.parametrize("preset,kernel,tol", [
    ("seed", "poly6", 0.012),     # poly6 lattice sum at h = 2s is 1.0098
    ("wcsph", "cubic", 1e-3),     # cubic spline at h = 2s: 1.0000 on the lattice
    ("wcsph", "wendland", 5e-3),  # Wendland C2 at h = 3s: 1.0031
    ("dfsph", "cubic", 1e-3),
])
def test_interior_density_at_rest(preset, kernel, tol):
    f = _solver(preset, hi=(0.3, 0.3, 0.3), kernel=kernel)
    f.neighbors()
    f.density()
    s, P = f.state, f.params
    inner = np.all(np.abs(s.x - 0.15) < 0.15 - P.h - 1e-9, axis=1)
    assert inner.sum() > 10
    err = np.abs(s.rho[inner] / P.rest_density - 1.0)
    assert err.max() < tol


def test_report_mass_formula():
    # m = rho0 V / n for a block of whole cells
    x = sample_block([0, 0, 0], [0.1, 0.2, 0.3], S)
    assert x.shape[0] == 5 * 10 * 15
    assert 997.0 * 0.1 * 0.2 * 0.3 / x.shape[0] == pytest.approx(997.0 * S**3)


def _run_block(preset, threads, steps=25):
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        f = _solver(preset, jitter=0.1, seed=5)
        f.state.v[:, 0] = 0.5
        for _ in range(steps):
            dt, _n = f.plan()
            f.step(dt)
        o = f.state.order_by_id()
        return f.state.x[o].copy(), f.state.v[o].copy(), f.state.rho[o].copy()
    finally:
        numba.set_num_threads(old)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
@pytest.mark.parametrize("preset", ["seed", "wcsph", "dfsph"])
def test_parallel_equals_one_thread(preset):
    a = _run_block(preset, 1)
    b = _run_block(preset, 2)
    for u, w in zip(a, b):
        # per-particle passes do not depend on the thread count; DFSPH's mean error is a
        # parallel reduction (summation order), so allow round-off there
        np.testing.assert_allclose(u, w, rtol=1e-10, atol=1e-12)


def test_block_keeps_particles_and_ids():
    f = _solver("wcsph", jitter=0.1)
    n = f.state.n
    for _ in range(10):
        dt, _n = f.plan()
        f.step(dt)
    assert sorted(f.state.ids.tolist()) == list(range(n))
    assert np.all(np.isfinite(f.state.x))


def test_fixed_step_above_bound_substeps_and_warns_once():
    f = _solver("seed")
    with pytest.warns(RuntimeWarning, match="sub-stepping"):
        dt, n = f.plan()
    assert n > 1 and dt * n == pytest.approx(0.02)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.plan()  # second time: silent


@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_plan_never_leaves_a_sliver(preset):
    f = _solver(preset)
    f.state.v[:] = (0.0, 0.0, -2.0)
    bound = f.max_dt()
    assert f.plan()[0] == pytest.approx(bound)
    assert f.plan(3.0 * bound)[0] == pytest.approx(bound)
    assert f.plan(1.5 * bound)[0] == pytest.approx(0.75 * bound)  # split, not bound + 0.5
    assert f.plan(0.3 * bound)[0] == pytest.approx(0.3 * bound)
    # the rest in the fewest equal steps: 2.2 bounds in three of 0.733, not 1 + 0.6 + 0.6
    assert f.plan(2.2 * bound)[0] == pytest.approx(2.2 * bound / 3.0)
    # a hair over one step (round-off of t_end - t) is one step, not two halves
    assert f.plan(bound * (1.0 + 1e-12))[0] == pytest.approx(bound)
    assert f.plan(2.0 - (2.0 - bound))[0] == pytest.approx(bound)
    # farther than EQUAL_STEPS steps off: the bound itself (a long run's steps as they were)
    from sph_bullet.fluid.solver import EQUAL_STEPS
    assert f.plan((EQUAL_STEPS + 0.5) * bound)[0] == bound
    assert f.plan((EQUAL_STEPS - 0.5) * bound)[0] == pytest.approx(bound * (EQUAL_STEPS - 0.5)
                                                                    / EQUAL_STEPS)


def test_the_steps_to_a_frame_are_alike_and_do_not_kick_still_water():
    """A dfsph still tank (issue 33's, the physical-viscosity recipe) stepped to frames 20 ms
    apart while its step bound is 5 ms, then to 2 s: within each frame the steps are equal;
    over the last frame the rms speed does not jump (measured 2026-12-25: 21.5-23.5 mm/s over
    the last steps; the same run cut its last step in two by round-off of t_end - t, and read
    31 mm/s after the first half). Bound: the rms at 2 s within 15% of the mean over the
    frame before it."""
    from sph_bullet.tools.validate import still_tank
    sim = still_tank("dfsph")
    frame, rms = 0.02, []
    while sim.state.t < 2.0 - 1e-9:
        end = min(2.0, (round(sim.state.t / frame) + 1) * frame)
        sizes = []
        while sim.state.t < end - 1e-12:
            t0 = sim.state.t
            sim.step(end - sim.state.t)
            sizes.append(sim.state.t - t0)
            if sim.state.t > 2.0 - 2 * frame:
                rms.append(float(np.sqrt((sim.state.v ** 2).sum(1).mean())))
        assert max(sizes) - min(sizes) < 1e-9 * frame, sizes
    assert sim.state.t == pytest.approx(2.0) and sim.escaped == 0
    sim.close()
    steps = len(rms) // 2
    before = np.mean(rms[:steps])
    assert abs(rms[-1] - before) < 0.15 * before, (rms[-1], before)


@pytest.mark.parametrize("cfl", [0.25, 0.4, 0.5])
def test_dfsph_step_is_its_cfl_number_in_particle_diameters(cfl):
    f = _solver("dfsph", cfl=cfl)
    f.state.v[:] = (5.0, 0.0, 0.0)  # fast enough that the displacement bound governs
    f.state.a[:] = (0.0, 0.0, -9.81)
    f.state.steps = 1
    assert f.max_dt() == pytest.approx(cfl * 2.0 * f.params.radius / 5.0)
    w = _solver("wcsph")
    w.state.v[:] = (5.0, 0.0, 0.0)
    w.state.steps = 1
    assert w.max_dt() <= 0.5 * w.params.radius / 5.0 + 1e-15  # explicit: half a radius


def test_surface_tension_and_xsph_switch_off():
    # sigma = 0 and eps = 0 give exactly the forces without those terms (seed preset)
    f = _random_cloud("seed", seed=3)
    s, P = f.state, f.params
    a1, a2, dv = np.zeros_like(s.x), np.zeros_like(s.x), np.zeros_like(s.x)
    g = np.array([0, 0, -9.81])
    args = (s.x, s.v, s.rho, s.p, f.grid.nbr, f.grid.cnt, s.mass, P.h, P.viscosity)
    seed_forces(*args, 0.0, 7.0, 0.0, g, P.rest_density, f.walls.d, f.walls.n, f.dphi, OPEN, a1, dv)
    assert np.all(dv == 0.0)
    seed_forces(*args, 0.0728, 7.0, 0.5, g, P.rest_density, f.walls.d, f.walls.n, f.dphi, OPEN, a2,
                dv)
    assert np.any(a1 != a2) and np.any(dv != 0.0)


def _dfsph_tank_after_5_steps(**fluid):
    """A small DFSPH tank after five steps (v and p not trivial), walls queried and neighbour
    lists built at the current positions: (sim, fluid solver, state, params, walls, n, V, kernel)."""
    from sph_bullet.tools.validate import _tank_sim
    sim = _tank_sim("dfsph", 0.0125, (0.1, 0.1), 0.06, 0.1, **fluid)
    for _ in range(5):
        sim.step()
    f, s, P = sim.fluid, sim.state, sim.params
    sim.colliders.query(s.x, sim.walls)
    f.half_pairs = False  # full lists: the full-list kernels are the tests' reference
    f.neighbors()
    return sim, f, s, P, f.walls, s.n, s.mass / P.rest_density, KERNEL_NAMES[P.kernel]


def test_dfsph_divergence_solve_makes_its_minimum_then_iterates_while_over_tolerance(
        monkeypatch):
    """One divergence iteration when v_t meets the tolerance (still water: div = 0; the
    minimum, as SPlisHSPlasH), more when it does not (a converging velocity field, compression
    90 /s against 1 /s allowed at dt = 1 ms; 3 iterations measured), none with
    MIN_DIVERGENCE_ITERATIONS = 0. Each case starts from the same positions, with the walls
    queried and the neighbour lists built there."""
    import sph_bullet.fluid.dfsph as dfsph
    sim, f, s, P, w, n, vol, kind = _dfsph_tank_after_5_steps()
    x0, dt = s.x.copy(), 1e-3

    def divergence_iterations(v):
        s.x[:] = x0
        s.v[:] = v
        sim.colliders.query(s.x, sim.walls)
        f.neighbors()
        f.step(dt)
        return f.pressure.iterations_divergence

    assert divergence_iterations(0.0) == 1
    assert divergence_iterations(-30.0 * (x0 - x0.mean(axis=0))) >= 2
    monkeypatch.setattr(dfsph, "MIN_DIVERGENCE_ITERATIONS", 0)
    assert divergence_iterations(0.0) == 0
    sim.close()


@pytest.mark.parametrize("least", [0, 1, 2, 3])
def test_dfsph_density_solve_makes_its_minimum_then_iterates_while_over_tolerance(least):
    """``fluid.min_density_iterations``: exactly the minimum where the tolerance (0.1%) is met
    from the start (the tank after five steps: 0.07% measured), more where the water is
    compressed (positions drawn 2% towards their centre: 3 iterations measured for minima 0-2),
    and then the last check meets the tolerance. Each case from the same velocities (zero),
    walls queried and lists built at its positions."""
    sim, f, s, P, w, n, vol, kind = _dfsph_tank_after_5_steps(min_density_iterations=least)
    x0, dt = s.x.copy(), 1e-3

    def density_iterations(x):
        s.x[:] = x
        s.v[:] = 0.0
        sim.colliders.query(s.x, sim.walls)
        f.neighbors()
        f.step(dt)
        return f.pressure.iterations_density, f.pressure.last_density_error

    assert density_iterations(x0)[0] == least
    it, err = density_iterations(x0.mean(axis=0) + 0.98 * (x0 - x0.mean(axis=0)))
    assert it >= max(least, 1)
    assert it > least or least == 3
    if it > least:
        assert err <= P.density_tolerance
    sim.close()
    with pytest.raises(ConfigError, match="fluid.min_density_iterations"):
        FluidParams.from_preset("dfsph", min_density_iterations=5, max_iterations=4)
    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="fluid.min_density_iterations"):
            FluidParams.from_preset("dfsph", min_density_iterations=bad)

def test_dfsph_fused_first_pass_equals_the_separate_sums():
    """The first pass, dfsph_begin (density, alpha, the pairs' divergence and the warm start's
    velocity change in one pass) against the separate kernels and the alpha formula, with
    walls, after a few steps so that v and p are not trivial; and the force pass's divergence
    against the stiffness pass's."""
    from sph_bullet.fluid.density import summation_density
    from sph_bullet.fluid.dfsph import (dfsph_apply, dfsph_stiffness, dfsph_stiffness_from,
                                        first_pass)
    sim, f, s, P, w, n, vol, kind = _dfsph_tank_after_5_steps()
    k_warm = np.random.default_rng(0).uniform(0, 50.0, n)
    rho, alpha, div, dvw = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 3))
    gc = np.zeros((n, 3))  # grad of rho / rho0 (the shifting's)
    gw = np.zeros(f.grid.nbr.shape)  # the pair cache in float64: the sums to round-off
    dt = 1e-3
    first_pass(kind, False)(s.x, s.v, f.grid.nbr, f.grid.cnt, s.mass, vol, P.h, P.rest_density,
                            w.ds, w.g, f.phi, f.dphi, f.wall_weight, k_warm, dt, OPEN, rho, alpha, div, dvw, gw, gc)
    rho_ref = np.zeros(n)
    summation_density(s.x, f.grid.nbr, f.grid.cnt, s.mass, P.h, f.dens_kind, P.rest_density,
                      w.ds, f.phi, OPEN, rho_ref)
    assert np.abs(rho - rho_ref).max() < 1e-9 * P.rest_density
    # divergence: with alpha = 1 and dt = 1 the divergence-mode stiffness is max(div, 0)
    ones, k_ref, k_new, k_forces = np.ones(n), np.zeros(n), np.zeros(n), np.zeros(n)
    dfsph_stiffness(s.x, s.v, f.grid.nbr, f.grid.cnt, gw, P.h, ones, ones, w.ds, w.g,
                    w.v, f.dphi, 1.0, False, OPEN, k_ref)
    dfsph_stiffness_from(s.v, div, 1.0, ones, ones, w.ds, w.g, w.v, f.dphi, P.h, 1.0, False,
                         k_new)
    scale = np.abs(k_ref).max()
    assert scale > 0
    assert np.abs(k_new - k_ref).max() < 1e-9 * scale
    # the force pass reads the solver's pair cache (float32), which dfsph_begin fills
    f.pressure._buffers(f)
    first_pass(kind, False)(s.x, s.v, f.grid.nbr, f.grid.cnt, s.mass, vol, P.h, P.rest_density,
                            w.ds, w.g, f.phi, f.dphi, f.wall_weight, k_warm, dt, OPEN, np.zeros(n), np.zeros(n),
                            np.zeros(n), np.zeros((n, 3)), f.pressure.gw_pair,
                            np.zeros((n, 3)))
    f.pressure._forces(f)
    dfsph_stiffness_from(s.v, f.div, 1.0, ones, ones, w.ds, w.g, w.v, f.dphi, P.h, 1.0, False,
                         k_forces)
    assert np.abs(k_forces - k_ref).max() < 1e-5 * scale
    # the warm start's velocity change is what applying k_warm does to v
    v1 = s.v.copy()
    dfsph_apply(s.x, v1, f.grid.nbr, f.grid.cnt, gw, P.h, k_warm, w.ds, w.g, f.dphi, f.wall_weight, dt, OPEN)
    assert np.abs((v1 - s.v) - dvw).max() < 1e-9 * np.abs(dvw).max()
    # the solver's float32 pair cache costs float32 round-off only
    gw32 = np.zeros(f.grid.nbr.shape, np.float32)
    first_pass(kind, False)(s.x, s.v, f.grid.nbr, f.grid.cnt, s.mass, vol, P.h, P.rest_density,
                            w.ds, w.g, f.phi, f.dphi, f.wall_weight, k_warm, dt, OPEN, rho, alpha, div, dvw, gw32, gc)
    k32, v32 = np.zeros(n), s.v.copy()
    dfsph_stiffness(s.x, s.v, f.grid.nbr, f.grid.cnt, gw32, P.h, ones, ones, w.ds, w.g,
                    w.v, f.dphi, 1.0, False, OPEN, k32)
    assert np.abs(k32 - k_ref).max() < 1e-5 * scale
    dfsph_apply(s.x, v32, f.grid.nbr, f.grid.cnt, gw32, P.h, k_warm, w.ds, w.g, f.dphi, f.wall_weight, dt, OPEN)
    assert np.abs((v32 - s.v) - dvw).max() < 1e-5 * np.abs(dvw).max()
    # alpha = 1 / D, D = (S + 2G).(S + G) + sum_j |V grad W_ij|^2, for a few particles
    from sph_bullet.fluid.kernels import accurate_dwdr, table_lookup
    for i in np.linspace(0, n - 1, 40).astype(int):
        js = f.grid.nbr[i, :f.grid.cnt[i]]
        rv = s.x[i] - s.x[js]
        r = np.linalg.norm(rv, axis=1)
        gw = np.array([vol * accurate_dwdr(kind, q, P.h) / q if q > 0 else 0.0 for q in r])
        grads = gw[:, None] * rv
        S = grads.sum(0)
        G = sum(table_lookup(f.dphi, w.ds[c, i], P.h) * w.g[c, i]
                for c in range(w.ds.shape[0]) if w.ds[c, i] < P.h)
        D = (S + 2 * G) @ (S + G) + (grads ** 2).sum()
        assert alpha[i] == pytest.approx(1.0 / D, rel=1e-9)
        # the concentration's gradient, S + G (``shifting``)
        assert np.abs(gc[i] - (S + G)).max() <= 1e-9 * (np.abs(S).max() + np.abs(G).max())
    sim.close()



def test_dfsph_first_pass_is_compiled_for_the_cubic_spline():
    """``first_pass`` is the pass compiled for the cubic spline (the kernel a constant of the
    compiled code, KERNEL_CONSTANT), the one kernel dfsph takes: its density is the summation
    density on full and half lists; another kernel is a ValueError, and dfsph's parameters
    refuse the Wendland kernel and supports over 2 spacings (``params`` DFSPH_SUPPORT: its
    solves run away there)."""
    from sph_bullet.fluid.dfsph import first_pass
    sim, f, s, P, w, n, vol, kind = _dfsph_tank_after_5_steps()
    assert kind == KERNEL_NAMES["cubic"]
    rho_ref = np.zeros(n)
    summation_density(s.x, f.grid.nbr, f.grid.cnt, s.mass, P.h, f.dens_kind, P.rest_density,
                      w.ds, f.phi, OPEN, rho_ref)

    def density(k, half):
        rho, gw = np.zeros(n), np.zeros(f.grid.nbr.shape)
        out = (rho, np.zeros(n), np.zeros(n), np.zeros((n, 3)))
        if half:
            G = f.grid
            G.build(s.x, dense=True, half=True)
            gw = np.zeros(G.hnbr.shape)
            first_pass(k, True)(s.x, s.v, G.hnbr, G.hcnt, G.hone, G.rows, s.mass, vol, P.h,
                                P.rest_density, w.ds, w.g, f.phi, f.dphi, f.wall_weight, np.zeros(n), 1e-3,
                                np.zeros((n, 9)), *out, gw, np.zeros((n, 3)))
            G.build(s.x, dense=True, half=False)
        else:
            first_pass(k, False)(s.x, s.v, f.grid.nbr, f.grid.cnt, s.mass, vol, P.h,
                                 P.rest_density, w.ds, w.g, f.phi, f.dphi, f.wall_weight, np.zeros(n), 1e-3, OPEN,
                                 *out, gw, np.zeros((n, 3)))
        return rho

    for half in (False, True):
        assert np.abs(density(kind, half) - rho_ref).max() < 1e-9 * P.rest_density
    with pytest.raises(ValueError, match="cubic spline only"):
        first_pass(KERNEL_NAMES["wendland"], False)
    sim.close()
    with pytest.raises(ConfigError, match="fluid.kernel: dfsph takes the cubic spline"):
        FluidParams.from_preset("dfsph", kernel="wendland")
    with pytest.raises(ConfigError, match="fluid.smoothing_length: dfsph's support may be at "
                                          "most 2 spacings.*2.2 spacings"):
        FluidParams.from_preset("dfsph", spacing=0.01, smoothing_length=0.022)
    FluidParams.from_preset("dfsph", spacing=0.01, smoothing_length=0.018)  # smaller: held


@pytest.mark.parametrize("model", ["artificial", "laminar"])
def test_dfsph_force_pass_from_the_pair_cache_equals_the_wcsph_pass(model):
    """dfsph_forces (viscosity, gravity and the pairs' divergence from the float32 pair cache)
    against wcsph_forces with p = 0, which evaluates the kernel itself."""
    from sph_bullet.fluid.dfsph import dfsph_forces, first_pass
    sim, f, s, P, w, n, vol, kind = _dfsph_tank_after_5_steps(viscosity_model=model,
                                                              viscosity=0.05)
    s.v[:] += np.random.default_rng(1).normal(0.0, 0.05, (n, 3))  # approaching pairs too
    gw = np.zeros(f.grid.nbr.shape, np.float32)
    first_pass(kind, False)(s.x, s.v, f.grid.nbr, f.grid.cnt, s.mass, vol, P.h, P.rest_density,
                            w.ds, w.g, f.phi, f.dphi, f.wall_weight, np.zeros(n), 1e-3, OPEN, np.zeros(n), np.zeros(n),
                            np.zeros(n), np.zeros((n, 3)), gw, np.zeros((n, 3)))
    a_ref, div_ref = np.zeros((n, 3)), np.zeros(n)
    force_pass(kind, VISC_MODEL[model], False)(
        s.x, s.v, s.rho, np.zeros(n), f.grid.nbr, f.grid.cnt, s.mass, P.h, P.alpha, P.c0,
        P.viscosity / P.rest_density, 0.0, 0.0, f.g, P.rest_density, w.ds, w.g, f.dphi_p, OPEN, a_ref,
        div_ref)
    hs = 0.5 * P.h
    av = 2.0 * s.mass * P.alpha * P.c0 * hs if model == "artificial" else 0.0
    lam = 20.0 * P.viscosity / P.rest_density * s.mass if model == "laminar" else 0.0
    a, div = np.zeros((n, 3)), np.zeros(n)
    dfsph_forces(s.x, s.v, s.rho, f.grid.nbr, f.grid.cnt, gw, 1.0 / vol, av, lam, 0.01 * hs * hs,
                 f.g, OPEN, a, div)
    visc_ref = a_ref - f.g
    assert np.abs(visc_ref).max() > 0.1  # the viscosity is not trivially zero here
    assert np.abs(a - a_ref).max() < 1e-5 * np.abs(visc_ref).max()
    assert np.abs(div - vol * div_ref).max() < 1e-5 * np.abs(vol * div_ref).max()
    sim.close()


def test_density_error_is_the_mean_and_largest_compression():
    """``FluidSolver.density_error`` (``density.compression``, one parallel pass) against NumPy:
    the mean and the largest ``max(rho/rho0 - 1, 0)``, stretched particles counting zero; an
    empty fluid gives zeros."""
    from sph_bullet.fluid.density import compression
    rho = np.random.default_rng(3).uniform(950.0, 1060.0, 100_001)
    e = np.maximum(rho / 1000.0 - 1.0, 0.0)
    mean, most = compression(rho, 1000.0)
    assert mean == pytest.approx(e.mean(), rel=1e-12) and most == e.max()
    assert 0.0 < mean < most
    assert compression(np.zeros(0), 1000.0) == (0.0, 0.0)
    f = _solver("dfsph")
    f.state.rho[:] = 1000.0
    f.state.rho[3] = 1002.0
    assert f.density_error() == (pytest.approx(0.002 / f.state.n), pytest.approx(0.002))


@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_a_hand_made_state_in_fortran_order_steps_as_the_c_ordered_one(preset):
    """A ``FluidState`` built by hand from Fortran-ordered (non C-contiguous) arrays: the solver
    takes C-contiguous float64 copies (the passes index the rows flattened), and five steps
    give the positions of the same state built with ``from_positions``."""
    from sph_bullet.fluid.state import FluidState
    a = _solver(preset, jitter=0.2)
    st = a.state
    b_state = FluidState(np.asfortranarray(st.x), np.asfortranarray(st.v),
                         np.asfortranarray(st.a), st.rho.astype(np.float32), st.p.copy(),
                         st.ids.copy(), st.mass)
    b = FluidSolver(a.params, b_state)
    assert b.state.x.flags.c_contiguous and b.state.rho.dtype == np.float64
    for f in (a, b):
        for _ in range(5):
            f.step(f.plan()[0])
    np.testing.assert_allclose(b.state.x, a.state.x, rtol=0, atol=1e-12)


def test_scan_state_matches_numpy():
    """The run guard's one-pass scan (escapes, first non-finite particle, largest |v|^2) against
    numpy, on 200k particles with NaNs and infs planted (both threads reduce)."""
    from sph_bullet.fluid.integrate import scan_state
    rng = np.random.default_rng(1)
    n = 200_000
    x = rng.uniform(-1.2, 1.2, (n, 3))
    v = rng.normal(0, 1, (n, 3))
    rho = np.full(n, 1000.0)
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    out, bad, v2 = scan_state(x, v, rho, lo, hi)
    assert out == int(np.any((x < lo) | (x > hi), axis=1).sum())
    assert bad == -1
    assert v2 == pytest.approx(float(np.einsum("ij,ij->i", v, v).max()), rel=1e-12)
    v[150_000, 1] = np.nan
    rho[120_000] = np.inf
    x[170_000, 2] = np.nan
    out, bad, v2 = scan_state(x, v, rho, lo, hi)
    assert bad == 120_000
    ok = np.isfinite(v).all(1) & np.isfinite(x).all(1) & np.isfinite(rho)
    assert v2 == pytest.approx(float(np.einsum("ij,ij->i", v[ok], v[ok]).max()), rel=1e-12)


@pytest.mark.parametrize("fluid", [{}, {"surface_tension": 0.07}, {"viscosity_model": "kelager"}])
def test_dfsph_force_pass_gives_the_volume_weighted_divergence_either_way(fluid):
    """The solver's force pass (the pair cache, or the WCSPH pass with surface tension or
    Kelager's viscosity) leaves in ``f.div`` the pairs' divergence times the particle volume,
    which the divergence solve's first check reads."""
    from sph_bullet.fluid.dfsph import dfsph_stiffness, first_pass
    sim, f, s, P, w, n, vol, kind = _dfsph_tank_after_5_steps(**fluid)
    f.pressure._buffers(f)
    first_pass(kind, False)(s.x, s.v, f.grid.nbr, f.grid.cnt, s.mass, vol, P.h, P.rest_density,
                            w.ds, w.g, f.phi, f.dphi, f.wall_weight, np.zeros(n), 1e-3, OPEN, np.zeros(n), np.zeros(n),
                            np.zeros(n), np.zeros((n, 3)), f.pressure.gw_pair,
                            np.zeros((n, 3)))
    f.pressure._forces(f)
    ones, k_ref = np.ones(n), np.zeros(n)
    no_walls = np.zeros((0, n)), np.zeros((0, n, 3)), np.zeros((0, n, 3))
    dfsph_stiffness(s.x, s.v, f.grid.nbr, f.grid.cnt, f.pressure.gw_pair, P.h, ones, ones,
                    *no_walls, f.dphi, 1.0, False, OPEN, k_ref)
    pair_div = np.where(k_ref > 0, k_ref, np.nan)  # k = max(div, 0) with alpha = dt = 1
    both = np.isfinite(pair_div)
    assert both.sum() > n // 10
    assert np.abs(f.div[both] - pair_div[both]).max() < 1e-5 * np.abs(pair_div[both]).max()
    sim.close()
