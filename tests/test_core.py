"""Physics of the fluid core: conservation, free fall, rest density, thread independence."""
import numba
import numpy as np
import pytest

from sph_bullet import FluidParams, FluidSolver, FluidState, sample_block
from sph_bullet.density import DENSITY_KERNEL, summation_density
from sph_bullet.forces import VISC_MODEL, seed_forces, wcsph_forces
from sph_bullet.kernels import KERNEL_NAMES
from sph_bullet.neighbors import HashGrid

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
    f.neighbors()
    s, P = f.state, f.params
    summation_density(s.x, f.grid.nbr, f.grid.cnt, s.mass, P.h, DENSITY_KERNEL[P.kernel],
                      P.rest_density, f.walls.d, f.phi, s.rho)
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
                    7.0, 0.0, g0, P.rest_density, f.walls.d, f.walls.n, f.dphi, a, f.dv)
    else:
        wcsph_forces(s.x, s.v, s.rho, s.p, f.grid.nbr, f.grid.cnt, s.mass, P.h,
                     KERNEL_NAMES[P.kernel], VISC_MODEL[visc], 0.1, P.c0, 1e-3, 0.0, 7.0,
                     g0, P.rest_density, f.walls.d, f.walls.n, f.dphi, a, np.empty(s.n))
    total = (s.mass * a).sum(axis=0)
    scale = np.abs(s.mass * a).sum()
    assert scale > 0
    # antisymmetric pair terms: the sum cancels to round-off (1e-10 relative)
    assert np.all(np.abs(total) <= 1e-10 * scale)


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
    s, P = f.state, f.params
    summation_density(s.x, f.grid.nbr, f.grid.cnt, s.mass, P.h, DENSITY_KERNEL[P.kernel],
                      P.rest_density, f.walls.d, f.phi, s.rho)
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
    seed_forces(*args, 0.0, 7.0, 0.0, g, P.rest_density, f.walls.d, f.walls.n, f.dphi, a1, dv)
    assert np.all(dv == 0.0)
    seed_forces(*args, 0.0728, 7.0, 0.5, g, P.rest_density, f.walls.d, f.walls.n, f.dphi, a2,
                dv)
    assert np.any(a1 != a2) and np.any(dv != 0.0)
