"""Validation cases (issue 5). Mass is exact; hydrostatic and dam break are held to the
issue's tolerances in the slow suite (``pytest -m slow``)."""
import pytest

from sph_bullet.validate import dam_break, hydrostatic, mass, read_csv


@pytest.mark.parametrize("preset", ["seed", "wcsph", "dfsph"])
def test_mass_and_count_exactly_conserved(preset):
    r = mass(preset, duration=0.15)
    assert r["passed"] and r["value"] == 0.0 and r["escaped"] == 0


def test_reference_data_is_the_experiment():
    head, ref = read_csv("martin_moyce_1952_square_n2_1_surge_front.csv")
    assert head[:2] == ["T", "Z"] and ref.shape[0] == 20 and ref[0, 1] == pytest.approx(1.11)


DFSPH_OPEN = pytest.mark.xfail(strict=True, reason=(
    "measured 2026-12-13 at 12.5 mm: dfsph bottom pressure +2.0% (the divergence tolerance now "
    "relative per step, as SPlisHSPlasH's; it was 9.6% low with an absolute 0.01 /s) but mean "
    "density error 0.38% against 0.2%: the water at rest is not still (68 mm/s rms, issue 8). "
    "Open in issue 5."))


@pytest.mark.slow
@pytest.mark.parametrize("preset,tol_p,tol_rho", [
    # wcsph measured 2026-12-13 at 12.5 mm: 1.9% low (dp/ddepth 9663), density error 0.24%;
    # close to the tolerance: the hydrostatic continuation of the wall pressure (needed for
    # Archimedes, tests/test_bodies.py) lets the side walls carry part of the weight
    ("wcsph", 0.02, 0.01),
    pytest.param("dfsph", 0.02, 0.002, marks=DFSPH_OPEN)])
def test_hydrostatic(preset, tol_p, tol_rho):
    r = hydrostatic(preset)
    assert r["mean_density_error"] < tol_rho
    assert r["value"] < tol_p


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_dam_break_front(preset):
    """Front RMS in Z over T <= 3 at 12 mm (measured 2026-12-13: wcsph 0.063 in 1.3 s with
    1,233 steps, dfsph 0.102 in 0.2 s with 108 steps; 0.16 and 0.21 before the walls'
    hydrostatic pressure and viscosity). Finer is not closer: 0.18-0.38 at 6-8 mm, the front
    runs ~13% ahead of the experiment's (free-slip floor, no gate; benchmarks/pareto.py)."""
    r = dam_break(preset)
    assert r["value"] <= 0.2


@pytest.mark.slow
def test_seed_dam_break_stays_stable():
    r = dam_break("seed")
    assert r["value"] < 5.0 and r["particles"] > 0


def test_dfsph_warm_start_saves_density_iterations():
    """The warm start (Bender & Koschier 2017) begins the density solve from the last step's
    pressure: in water settling in a tank it needs fewer iterations than a cold start."""
    import numpy as np

    from sph_bullet.validate import _tank_sim
    its = {}
    for warm in (False, True):
        sim = _tank_sim("dfsph", 0.0125, (0.25, 0.25), 0.1, 0.25, warm_start=warm)
        counts = []
        while sim.state.t < 0.3:
            sim.step(0.3 - sim.state.t)
            counts.append(sim.fluid.pressure.iterations_density)
        its[warm] = float(np.mean(counts[len(counts) // 2:]))
        assert sim.escaped == 0 and np.isfinite(sim.state.v).all()
        sim.close()
    assert its[True] < 0.8 * its[False], its
