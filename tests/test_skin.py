"""Kept neighbour lists (``fluid.neighbor_skin``, a Verlet skin): the lists reach (1 + skin) h
and are kept while no particle has moved more than skin h / 2 since their build. They must
hold every pair within h at every step they are kept, rebuild when a particle moves further,
and give the runs of lists rebuilt every step."""
import numpy as np
import pytest

from sph_bullet import FluidParams, FluidSolver, FluidState, sample_block
from sph_bullet.params import ConfigError
from sph_bullet.validate import _tank_sim

S = 0.02


def _pairs_listed(f):
    """Every pair (i < j) the fluid's lists hold (half or full)."""
    G = f.grid
    out = set()
    if G.half:
        for i in range(G.n):
            for j in G.hnbr[i, :G.hcnt[i] + G.hone[i]]:
                out.add((min(i, int(j)), max(i, int(j))))
    else:
        for i in range(G.n):
            for j in G.nbr[i, :G.cnt[i]]:
                if j != i:
                    out.add((min(i, int(j)), max(i, int(j))))
    return out


def _pairs_within(x, h):
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    i, j = np.nonzero(np.triu(d2 < h * h, 1))
    return set(zip(i.tolist(), j.tolist()))


def test_skin_is_validated_and_widens_the_derived_capacity():
    for bad in (-0.1, 1.5, "0.1", True):
        with pytest.raises(ConfigError, match="fluid.neighbor_skin"):
            FluidParams(neighbor_skin=bad)
    assert FluidParams(neighbor_skin=0.1).capacity > FluidParams().capacity
    assert FluidParams(neighbor_skin=0.1, max_neighbors=64).capacity == 64


@pytest.mark.parametrize("preset,half,skin", [("wcsph", True, 0.1), ("wcsph", False, 0.1),
                                              ("dfsph", True, 0.6)])
def test_kept_lists_hold_every_pair_within_h(preset, half, skin):
    """A splashing block (random velocities up to 1.5 m/s): at every step the lists are kept,
    each pair within h of the current positions is among them; some steps keep, some rebuild
    (dfsph's CFL step moves the fastest particle 0.2 h: a skin of 0.6 h keeps them 1-2 steps)."""
    P = FluidParams.from_preset(preset, spacing=S, height=0.2, neighbor_skin=skin)
    x = sample_block((0, 0, 0), (0.16, 0.16, 0.16), S)
    st = FluidState.from_positions(x, P.rest_density * S**3, P.rest_density)
    st.v[:] = np.random.default_rng(0).uniform(-1.5, 1.5, size=st.v.shape)
    f = FluidSolver(P, st)
    f.half_pairs = half
    checked = 0
    for _ in range(40):
        f.step(f.plan()[0])
        f.neighbors()
        if f._stale:
            assert _pairs_within(f.state.x, P.h) <= _pairs_listed(f)
            checked += 1
    assert checked >= 5 and f.builds >= 3, (checked, f.builds)
    assert f.grid.half == half


def test_lists_rebuild_when_a_particle_moves_past_half_the_skin():
    P = FluidParams.from_preset("wcsph", spacing=S, height=0.2, neighbor_skin=0.1)
    x = sample_block((0, 0, 0), (0.1, 0.1, 0.1), S)
    st = FluidState.from_positions(x, P.rest_density * S**3, P.rest_density)
    f = FluidSolver(P, st)
    f.neighbors()
    assert f.builds == 1
    f.state.x[7, 0] += 0.49 * f.skin  # within half the skin: kept
    f.neighbors()
    assert (f.builds, f.kept) == (1, 1) and f._stale
    f.state.x[7, 0] += 0.02 * f.skin  # now past it: rebuilt
    f.neighbors()
    assert (f.builds, f.kept) == (2, 1) and not f._stale
    f.reorder(np.arange(f.state.n)[::-1].copy())  # a reorder: the lists' indices are void
    f.neighbors()
    assert f.builds == 3
    f.neighbors(rebuild=True)
    assert f.builds == 4


def test_no_skin_rebuilds_every_step():
    P = FluidParams.from_preset("wcsph", spacing=S, height=0.2)
    x = sample_block((0, 0, 0), (0.1, 0.1, 0.1), S)
    f = FluidSolver(P, FluidState.from_positions(x, P.rest_density * S**3, P.rest_density))
    for _ in range(3):
        f.step(f.plan()[0])
    assert f.kept == 0 and f.builds == 3


def test_free_particle_bound_rebuilds_kept_lists():
    """The free particles' clearance searches the cells of the last build: with kept lists it
    first rebuilds them at the current positions."""
    P = FluidParams.from_preset("dfsph", spacing=S, height=0.5, neighbor_skin=0.1)
    x = sample_block((0, 0, 0), (0.1, 0.1, 0.1), S)
    x = np.vstack([x, [[0.05, 0.05, 0.3]]])
    st = FluidState.from_positions(x, P.rest_density * S**3, P.rest_density)
    st.v[-1] = (0.0, 0.0, -10.0)
    f = FluidSolver(P, st)
    f.neighbors()
    f.neighbors()  # kept
    assert f._stale
    f.free_dt(0.01, 0.0)
    assert not f._stale and f.builds == 2 and f.free_checked == 1


@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_tank_run_with_kept_lists_equals_the_rebuilt_one(preset):
    """Twenty steps of water settling in a tank with walls: the same states to round-off (the
    skin's extra pairs add exact zeros; the particles' order, and so the sums', differ)."""
    sims = [_tank_sim(preset, 0.0125, (0.1, 0.1), 0.06, 0.1, neighbor_skin=skin)
            for skin in (0.0, 0.1)]
    for sim in sims:
        for _ in range(20):
            sim.step()
    assert sims[1].fluid.kept > 0 and sims[0].fluid.kept == 0
    a, b = (sim.state for sim in sims)
    oa, ob = a.order_by_id(), b.order_by_id()
    vs = np.abs(a.v).max()
    assert vs > 1e-3
    assert np.abs(a.x[oa] - b.x[ob]).max() < 1e-9
    assert np.abs(a.v[oa] - b.v[ob]).max() < 1e-6 * vs
    assert np.abs(a.p[oa] - b.p[ob]).max() < 1e-6 * np.abs(a.p).max()
    for sim in sims:
        sim.close()
