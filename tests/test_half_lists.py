"""Half neighbour lists (each pair once, scattered to j): the lists against brute force, and
every pair pass over them against its full-list form, alone and over whole runs."""
from collections import Counter

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import assert_same_states
from sph_bullet import FluidParams, FluidSolver, FluidState, sample_block
from sph_bullet.fluid.hashing import brute_force_neighbors
from sph_bullet.fluid.periodic import OPEN
from sph_bullet.fluid.neighbors import INDEX, HashGrid, NeighborOverflow

S = 0.02


def _dense(x, h, capacity=256, grow=False):
    """A grid with half lists of ``x`` put into cell order; returns (grid, ordered x)."""
    g = HashGrid(x.shape[0], h, capacity, grow=grow)
    xs = np.ascontiguousarray(x[g.spatial_order(x)])
    g.build(xs, dense=True, half=True)
    return g, xs


def _check_half_lists(g, xs, h):
    """Against brute force: each pair within h either once among the scattered entries (both
    particles in one run) or twice among the one-sided ones (once in each row, the particles
    in different runs); self nowhere; ``deg`` the full counts."""
    assert g.half
    n = xs.shape[0]
    ref_nbr = np.empty((n, 512), INDEX)
    ref_cnt = np.zeros(n, np.int32)
    brute_force_neighbors(xs, h, ref_nbr, ref_cnt)
    run = np.searchsorted(g.rows, np.arange(n), side="right") - 1
    scattered, one_sided = set(), []
    for i in range(n):
        row = g.hnbr[i, :g.hcnt[i] + g.hone[i]].tolist()
        assert i not in row  # self excluded
        for k, j in enumerate(row):
            pair = (min(i, j), max(i, j))
            if k < g.hcnt[i]:
                assert run[i] == run[j]
                assert pair not in scattered  # once
                scattered.add(pair)
            else:
                assert run[i] != run[j]
                one_sided.append(pair)
    assert set(Counter(one_sided).values()) <= {2}  # twice: in i's row and in j's
    full = {(min(i, int(j)), max(i, int(j))) for i in range(n)
            for j in ref_nbr[i, :ref_cnt[i]] if j != i}
    assert scattered.isdisjoint(one_sided)
    assert scattered | set(one_sided) == full
    np.testing.assert_array_equal(g.deg, ref_cnt)  # full counts, self included
    assert g.pairs == int(ref_cnt.sum())


@pytest.mark.parametrize("spread", [0.3, 1.0])
def test_half_lists_hold_every_pair_once(spread):
    rng = np.random.default_rng(3)
    x = rng.uniform(-spread, spread, size=(3000, 3)) * [1.0, 0.5, 0.8]
    h = 0.08 if spread < 1 else 0.2
    g, xs = _dense(x, h)
    _check_half_lists(g, xs, h)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 300), h=st.floats(0.02, 0.3), offset=st.floats(-5, 5),
       seed=st.integers(0, 2**16))
def test_property_half_lists_equal_brute_force(n, h, offset, seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 0.5, size=(n, 3)) + offset
    g, xs = _dense(x, h)
    if g.half:
        _check_half_lists(g, xs, h)
    else:  # too sparse for the dense cell index: full lists from the hash table
        assert g.dense_cells < 0 and g.nbr.shape[0] == n


def test_particles_on_cell_borders_and_a_lattice():
    x = sample_block([0, 0, 0], [0.4, 0.4, 0.4], 0.04) - 0.02  # on the cell faces of h = 0.04
    g, xs = _dense(x, 0.0400001)
    _check_half_lists(g, xs, 0.0400001)


def test_rows_widen_silently_and_the_capacity_still_counts_full_neighbours():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 0.05, size=(400, 3))  # every particle neighbours every other
    g, xs = _dense(x, 0.1, capacity=512)
    assert g.hcnt.max() == 399  # the first particle lists all the others
    assert g.hnbr.shape[1] >= 399 > int(HashGrid.HALF_WIDTH * 512)  # widened, no error
    _check_half_lists(g, xs, 0.1)
    with pytest.raises(NeighborOverflow, match="400 neighbours.*max_neighbors = 300"):
        _dense(x, 0.1, capacity=300)
    with pytest.warns(RuntimeWarning, match="400 neighbours.*raised to 600"):
        g, xs = _dense(x, 0.1, capacity=300, grow=True)
    _check_half_lists(g, xs, 0.1)


def test_rows_narrow_to_the_longest_row_and_widen_again():
    # FITTED_ROWS: rows far wider than the longest are narrowed at the next build (the lists'
    # padding is memory traffic in every pass); a longer row later widens them again; the
    # lists stay exact throughout
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 0.6, size=(4000, 3))
    g, xs = _dense(x, 0.08, capacity=256)
    first = g.hnbr.shape[1]
    longest = int((g.hcnt + g.hone).max())
    slack = max(4, longest // 8)
    assert first == int(HashGrid.HALF_WIDTH * 256) > longest + slack + 2
    g.build(xs, dense=True, half=True)
    assert g.hnbr.shape[1] == longest + slack  # narrowed
    _check_half_lists(g, xs, 0.08)
    g.build(xs, dense=True, half=True)
    assert g.hnbr.shape[1] == longest + slack  # kept
    packed = np.concatenate([xs, rng.uniform(0.0, 0.03, size=(60, 3))])  # a dense clump
    xp = np.ascontiguousarray(packed[g.spatial_order(packed)])
    g.build(xp, dense=True, half=True)
    assert g.hnbr.shape[1] >= int((g.hcnt + g.hone).max()) > longest + slack  # widened
    _check_half_lists(g, xp, 0.08)


def test_runs_cover_the_particles_in_order_and_split_them_evenly():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 0.6, size=(5000, 3))
    g, xs = _dense(x, 0.05)
    r = g.rows
    assert r[0] == 0 and r[-1] == 5000 and np.all(np.diff(r) >= 0)
    assert r.shape[0] == numba.get_num_threads() + 1
    # runs of cells of about 256 particles dealt out evenly: within one run of cells
    sizes = np.diff(r)
    assert sizes.max() - sizes.min() <= 2 * 256 + 64
    assert g.hone.sum() > 0 or r.shape[0] == 2  # boundary pairs between runs, listed twice
    assert g.hone.sum() < 0.1 * g.hcnt.sum()


def _solver(preset, half, walls=False, **kw):
    P = FluidParams.from_preset(preset, spacing=S, height=0.3, **kw)
    x = sample_block([0, 0, 0], [0.16, 0.16, 0.3], S)
    x = x + 0.1 * S * np.random.default_rng(2).uniform(-1, 1, x.shape)
    st = FluidState.from_positions(x, P.rest_density * S**3, P.rest_density)
    st.v[:, 0] = 0.4 * np.sin(12.0 * st.x[:, 2])
    f = FluidSolver(P, st)
    f.half_pairs = half
    return f


@pytest.mark.parametrize("preset,kw", [
    ("wcsph", {}), ("wcsph", {"viscosity_model": "laminar", "viscosity": 0.05}),
    ("wcsph", {"viscosity_model": "kelager", "viscosity": 0.05}),
    ("wcsph", {"density": "continuity", "viscosity_model": "morris", "viscosity": 0.05}),
    ("dfsph", {}), ("dfsph", {"viscosity_model": "kelager", "viscosity": 0.05})])
def test_runs_on_half_lists_equal_runs_on_full_lists(preset, kw):
    """Thirty adaptive steps of a falling, sheared block: positions and velocities agree to
    round-off grown over the run (1e-9 relative), densities to 1e-9 rho0."""
    a, b = _solver(preset, False, **kw), _solver(preset, True, **kw)
    for f in (a, b):
        for _ in range(30):
            f.step(f.plan()[0])
    assert b.grid.half and not a.grid.half
    assert a.state.t == pytest.approx(b.state.t, rel=1e-9)
    oa, ob = a.state.order_by_id(), b.state.order_by_id()
    vs = np.abs(a.state.v).max()
    assert vs > 0.3
    assert np.abs(a.state.x[oa] - b.state.x[ob]).max() < 1e-9
    assert np.abs(a.state.v[oa] - b.state.v[ob]).max() < 1e-9 * vs
    assert np.abs(a.state.rho[oa] - b.state.rho[ob]).max() < 1e-9 * a.params.rest_density


def test_surface_tension_and_the_seed_keep_full_lists():
    for preset, kw in (("seed", {"dt": 1e-3}), ("wcsph", {"surface_tension": 0.07})):
        f = _solver(preset, True, **kw)
        f.step(f.plan()[0])
        assert not f.grid.half and f.grid.nbr.shape[0] == f.state.n


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
def test_half_passes_hold_when_the_thread_count_changes_after_the_build():
    """The runs are split for the threads at the build; a pass run on fewer threads still
    visits every run (the same sums to round-off)."""
    from sph_bullet.fluid.density import summation_density_half
    f = _solver("wcsph", True)
    f.neighbors()
    s, P, G = f.state, f.params, f.grid
    assert G.rows.shape[0] == numba.get_num_threads() + 1
    ref = np.zeros(s.n)
    summation_density_half(s.x, G.hnbr, G.hcnt, G.hone, G.rows, s.mass, P.h, f.dens_kind,
                           P.rest_density, f.walls.ds, f.phi, G.scatter(1), ref)
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        one = np.zeros(s.n)
        summation_density_half(s.x, G.hnbr, G.hcnt, G.hone, G.rows, s.mass, P.h,
                               f.dens_kind, P.rest_density, f.walls.ds, f.phi, G.scatter(1),
                               one)
    finally:
        numba.set_num_threads(old)
    np.testing.assert_array_equal(one, ref)
    assert np.all(G.scatter(1) == 0.0)  # the passes leave their accumulators zero


def _tank(preset, half, **fluid):
    from sph_bullet.tools.validate import _tank_sim
    sim = _tank_sim(preset, 0.0125, (0.1, 0.1), 0.06, 0.1, **fluid)
    sim.fluid.half_pairs = half
    return sim


@pytest.mark.parametrize("preset,fluid", [("wcsph", {}), ("dfsph", {}),
                                          ("wcsph", {"density": "continuity"})])
def test_tank_runs_with_walls_on_half_lists_equal_full_lists(preset, fluid):
    """Ten steps of water settling in a tank (walls in every pass: density or its rate,
    pressure mirroring, DFSPH's wall gradient): the same states to round-off."""
    sims = [_tank(preset, half, **fluid) for half in (False, True)]
    for sim in sims:
        for _ in range(10):
            sim.step()
    assert sims[1].fluid.grid.half and not sims[0].fluid.grid.half
    assert sims[1].walls.count > 0
    assert_same_states(sims[0].state, sims[1].state, 1e-9, 1e-7, 1e-7)
    for sim in sims:
        sim.close()


def test_dfsph_half_passes_equal_the_full_passes_with_walls():
    """Each DFSPH pass on the half lists against its full-list form on the same particles, at
    a tank's walls after five steps, with a warm-start stiffness and a velocity field that
    make every term count (float64 pair caches: round-off only)."""
    from sph_bullet.fluid import dfsph as D
    from sph_bullet.fluid.forces import VISC_MODEL, viscosity_coefficients
    from sph_bullet.fluid.kernels import KERNEL_NAMES
    sim = _tank("dfsph", True, viscosity_model="laminar", viscosity=0.05)
    for _ in range(5):
        sim.step()
    f, s, P = sim.fluid, sim.state, sim.params
    sim.colliders.query(s.x, sim.walls)
    f.neighbors()
    G, w, n, dt = f.grid, f.walls, s.n, 1e-3
    hn, hc, ho, rows = G.hnbr.copy(), G.hcnt.copy(), G.hone.copy(), G.rows.copy()
    G.build(s.x, dense=True, half=False)
    fn, fc = G.nbr, G.cnt
    rng = np.random.default_rng(4)
    k = rng.uniform(0.0, 50.0, n)
    v = s.v + rng.normal(0.0, 0.05, (n, 3))
    kind, vol = KERNEL_NAMES[P.kernel], s.mass / P.rest_density

    def acc(c):
        return np.zeros((n, c))

    outs = []
    for half in (False, True):
        o = {"rho": np.zeros(n), "alpha": np.zeros(n), "div": np.zeros(n),
             "dv": np.zeros((n, 3)), "grad_c": np.zeros((n, 3))}
        gw = np.zeros(hn.shape if half else fn.shape)
        if half:
            D.first_pass(kind, True)(s.x, v, hn, hc, ho, rows, s.mass, vol, P.h, P.rest_density,
                                     w.ds, w.g, f.phi, f.dphi, f.wall_weight, k, dt, acc(9), o["rho"],
                                     o["alpha"], o["div"], o["dv"], gw, o["grad_c"])
        else:
            D.first_pass(kind, False)(s.x, v, fn, fc, s.mass, vol, P.h, P.rest_density, w.ds,
                                      w.g, f.phi, f.dphi, f.wall_weight, k, dt, OPEN, o["rho"], o["alpha"],
                                      o["div"], o["dv"], gw, o["grad_c"])
        rho_n = o["rho"] / P.rest_density
        o["k"] = np.zeros(n)
        args = (P.h, rho_n, o["alpha"], w.ds, w.g, w.v, f.dphi, dt, True)
        if half:
            o["err"] = D.dfsph_stiffness_half(s.x, v, hn, hc, ho, rows, gw, *args, acc(1), o["k"])
        else:
            o["err"] = D.dfsph_stiffness(s.x, v, fn, fc, gw, *args, OPEN, o["k"])
        o["v"] = v.copy()
        if half:
            D.dfsph_apply_half(s.x, o["v"], hn, hc, ho, rows, gw, P.h, k, w.ds, w.g, f.dphi, f.wall_weight, dt,
                               acc(3))
        else:
            D.dfsph_apply(s.x, o["v"], fn, fc, gw, P.h, k, w.ds, w.g, f.dphi, f.wall_weight, dt, OPEN)
        av, lam, eta2 = viscosity_coefficients(VISC_MODEL["laminar"], s.mass, P.h, P.alpha,
                                               P.c0, P.viscosity / P.rest_density)
        o["a"], o["fdiv"] = np.zeros((n, 3)), np.zeros(n)
        if half:
            D.dfsph_forces_half(s.x, v, o["rho"], hn, hc, ho, rows, gw, 1.0 / vol, av, lam, eta2,
                                f.g, acc(4), o["a"], o["fdiv"])
        else:
            D.dfsph_forces(s.x, v, o["rho"], fn, fc, gw, 1.0 / vol, av, lam, eta2, f.g, OPEN,
                           o["a"], o["fdiv"])
        o["v"] -= v
        o["a"] -= f.g
        outs.append(o)
    full, half = outs
    assert np.abs(w.ds).min() < P.h  # particles at the walls
    for key in ("rho", "alpha", "div", "dv", "grad_c", "k", "v", "a", "fdiv"):
        scale = np.abs(full[key]).max()
        assert scale > 0, key
        assert np.abs(half[key] - full[key]).max() <= 1e-9 * scale, key
    assert half["err"] == pytest.approx(full["err"], rel=1e-9)
    sim.close()
