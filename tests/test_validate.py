"""Validation cases (issue 5). Mass is exact; hydrostatic (small tank) and dam break are held
to the issue's tolerances, the dam break in the slow suite (``pytest -m slow``); the regression
guards at the end hold dfsph and wcsph at their measured figures, the 12 mm dam break included."""
import functools

import numpy as np
import pytest

from sph_bullet.fluid.params import ConfigError, FluidParams
from sph_bullet.tools.validate import dam_break, hydrostatic, mass, read_csv, spheric2

# each preset's hydrostatic and 12 mm dam-break case run once per process (the tolerance tests
# and the regression guards below read the same results; the results are not modified)
_hydrostatic = functools.lru_cache(maxsize=None)(hydrostatic)
_dam_break = functools.lru_cache(maxsize=None)(dam_break)


@pytest.mark.parametrize("preset", ["seed", "wcsph", "dfsph"])
def test_mass_and_count_exactly_conserved(preset):
    r = mass(preset, duration=0.15)
    assert r["passed"] and r["value"] == 0.0 and r["escaped"] == 0


def test_reference_data_is_the_experiment():
    head, ref = read_csv("martin_moyce_1952_square_n2_1_surge_front.csv")
    assert head[:2] == ["T", "Z"] and ref.shape[0] == 20 and ref[0, 1] == pytest.approx(1.11)


@pytest.mark.parametrize("preset,tol_p,tol_rho", [
    # measured 2026-12-13 at 12.5 mm (4,800 particles): wcsph bottom pressure +0.14%, mean
    # density error 0.25% (11 s); dfsph -0.75%, 0.097% (3 s; -1.5% cold, -0.5% cold with alpha
    # 0.1: its artificial viscosity, between approaching particles only, carries a little of
    # the weight). Before the ghost-lattice volume maps and the contacts at 0.5 r: wcsph -1.9%,
    # 0.24%; dfsph +2.0%, 0.38% (its water at rest sank into the tank's edges and sat on the
    # contacts compressed)
    ("wcsph", 0.02, 0.01),
    ("dfsph", 0.02, 0.002)])
def test_hydrostatic(preset, tol_p, tol_rho):
    r = _hydrostatic(preset)
    assert r["mean_density_error"] < tol_rho
    assert r["value"] < tol_p


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_dam_break_front(preset):
    """Front RMS in Z over T <= 3 at 12 mm (measured 2026-12-13: wcsph 0.048 in 1.6 s with
    1,233 steps, dfsph 0.044 in 0.2 s with 105 steps (0.039 cold); 0.063 and 0.102 before the ghost-lattice
    edges, 0.16 and 0.21 before the walls' hydrostatic pressure and viscosity). Finer is not
    closer: 0.18-0.26 at 6-8 mm, the front runs ahead of the experiment's (free-slip floor, no
    gate; benchmarks/pareto.py)."""
    r = _dam_break(preset)
    assert r["value"] <= 0.2


@pytest.mark.slow
def test_seed_dam_break_stays_stable():
    r = dam_break("seed")
    assert r["value"] < 5.0 and r["particles"] > 0


def test_dfsph_warm_start_saves_density_iterations():
    """The warm start (Bender & Koschier 2017) begins the density solve from a share of the
    last step's pressure: in water settling in a tank it needs fewer iterations than a cold
    start, and a share of 0.5 (``warm_start = 0.5``) fewer than none but more than the
    default's 0.8 (``warm_start = true``)."""
    import numpy as np

    from sph_bullet.fluid.dfsph import WARM_START, warm_share
    from sph_bullet.tools.validate import _tank_sim
    assert (warm_share(True), warm_share(False), warm_share(0.5)) == (WARM_START, 0.0, 0.5)
    its = {}
    for warm in (False, 0.5, True):
        sim = _tank_sim("dfsph", 0.0125, (0.25, 0.25), 0.1, 0.25, warm_start=warm)
        counts = []
        while sim.state.t < 0.3:
            sim.step(0.3 - sim.state.t)
            counts.append(sim.fluid.pressure.iterations_density)
        its[warm] = float(np.mean(counts[len(counts) // 2:]))
        assert sim.escaped == 0 and np.isfinite(sim.state.v).all()
        sim.close()
    assert its[True] < 0.8 * its[False], its
    assert its[True] < its[0.5] < its[False], its
    for bad in (1.5, -0.1, float("nan"), "yes"):
        with pytest.raises(ConfigError, match="fluid.warm_start: must be true, false or a share"):
            FluidParams.from_preset("dfsph", warm_start=bad)


@pytest.mark.parametrize("preset,tol_p,tol_front", [
    # measured 2026-12-17: 0.27% with the Numba cache loaded and 0.63% compiled afresh (the
    # machine code differs, and so does the round-off the solve's tolerance leaves), 0.0436
    # either way and with 1 or 2 threads. 2026-12-22: 0.44% at b46e73e, 0.79% (cached) and
    # 0.92% (compiled afresh) at b4ed576, whose pair helpers compute the same sums in another
    # form (the nearest image folded away: b4ed576 with b46e73e's dfsph.py gives 0.44% again):
    # the figure moves by +-0.3% with the machine code, so the guard is the 1%. The
    # tenth entry's estimated first density stiffness (docs/performance.md) passed the
    # tolerances above at 1.24% and 0.0490; this guard fails it. 2026-12-25: the front 0.0520
    # with the walls' friction (``fluid.wall_friction``, 0.005 by default; 0.0436 without it,
    # while at 8 and 6 mm it falls from 0.205 and 0.260 to 0.134 and 0.159).
    ("dfsph", 0.010, 0.055),
    # measured 2026-12-17 (eleventh entry): 0.40% compiled afresh on 2 threads, 0.53% from
    # the cache on 1, 0.0475 either way (1,233 steps); 2026-12-25: the front 0.0250 with the
    # walls' friction
    ("wcsph", 0.008, 0.030)])
def test_accuracy_holds_at_its_recorded_figures(preset, tol_p, tol_front):
    """A regression guard tighter than the issue's tolerances above: the preset's hydrostatic
    bottom pressure error (an absolute value) under ``tol_p`` and its dam-break front RMS at
    12 mm at most ``tol_front``."""
    assert _hydrostatic(preset)["value"] < tol_p
    assert _dam_break(preset)["value"] <= tol_front


def test_probe_height_is_the_water_contiguous_from_the_floor():
    """SPHERIC 2's probe reading (``validate.probe_height``): the top of the column of water
    standing on the floor, plus half a spacing; spray above a gap of more than two spacings
    and water beside the column do not count; a column that does not reach the floor is dry."""
    from sph_bullet.tools.validate import probe_height
    s = 0.02
    layers = [(0.5 + k) * s for k in range(10)]  # 10 layers standing on the floor: 0.2 m
    column = [(1.0 + dx, 0.5 + dy, z) for z in layers for dx in (-0.005, 0.005)
              for dy in (-0.005, 0.005)]
    spray = [(1.0, 0.5, 0.2 + 3.0 * s), (1.0, 0.5, 0.2 + 3.5 * s)]
    beside = [(1.0 + 1.5 * s, 0.5, 0.5)]  # higher water, but outside the column
    x = np.array(column + spray + beside)
    assert probe_height(x, s, 1.0, 0.5) == pytest.approx(0.2, abs=1e-12)
    assert probe_height(np.array(column[4:] + spray), s, 1.0, 0.5) == pytest.approx(0.2)
    assert probe_height(np.array(spray), s, 1.0, 0.5) == 0.0  # nothing on the floor
    assert probe_height(x, s, 2.0, 0.5) == 0.0  # no water at all there
    # a wet floor, one layer: half a spacing above its centre
    assert probe_height(np.array([(2.0, 0.5, 0.5 * s)]), s, 2.0, 0.5) == pytest.approx(s)


def test_spheric2_reference_data_is_the_experiment():
    """The MARIN heights (copied from the shared reference, columns H1..H4 re-ordered to the
    probes as its header says): H4 starts in the reservoir at 0.547 m, H3 (0.5 m from the gate)
    wets first, H1 (behind the box) last."""
    head, ref = read_csv("spheric_test2_marin_water_heights_subsample.csv")
    assert head == ["t_s", "H1_m", "H2_m", "H3_m", "H4_m"]
    assert ref[0, 4] == pytest.approx(0.5467) and ref[-1, 0] == pytest.approx(4.9, abs=0.05)
    wet = [float(ref[np.argmax(ref[:, k] > 0.01), 0]) for k in (1, 2, 3)]
    assert wet[2] < wet[1] < wet[0]  # H3, then H2, then H1


@pytest.mark.slow
def test_spheric2_probe_heights_against_marin():
    """SPHERIC test 2 at the scene's 25 mm (43,120 particles, dfsph, 0-4 s, about 100 s on 2
    cores): the mean of the four probes' RMS height errors within 4 cm and none above 6 cm,
    nothing escaped (measured 2026-12-25 with the walls' friction: mean 3.37 cm; H1 5.0, H2
    2.2, H3 3.1, H4 3.2 cm; 3.53 cm at 9d572eb, runs spreading about 0.15 cm; 3.58 cm without
    it; the aim, 2-2.5 cm, is not reached yet: docs/validation.md)."""
    r = spheric2("dfsph")
    assert r["particles"] == 43120 and r["escaped"] == 0
    assert r["value"] <= 0.040 and max(r["rms"].values()) <= 0.06, r["rms"]
