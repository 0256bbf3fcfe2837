"""Stability under stress (issue 8): each case's bound is stated in ``sph_bullet/stress.py``."""
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sph_bullet import stress
from sph_bullet.params import FluidParams
from sph_bullet.simulation import Simulation

PRESETS = ["seed", "wcsph", "dfsph"]


@pytest.mark.parametrize("preset", PRESETS)
def test_fixed_step_far_above_the_bound_substeps_with_one_warning(preset):
    r = stress.overstep(preset)
    assert r["passed"] and r["value"] == 1 and not r["nan"]


@pytest.mark.parametrize("obstacle", [False, True], ids=["wall", "obstacle"])
@pytest.mark.parametrize("preset", PRESETS)
def test_block_at_10_m_s_into_wall_and_obstacle(preset, obstacle):
    r = stress.into(preset, obstacle=obstacle)
    assert r["escaped"] == 0 and not r["nan"] and r["passed"]
    assert r["max_speed"] >= 10.0  # it really hit at speed


@pytest.mark.parametrize("preset", ["wcsph", "dfsph"])
def test_stone_dropped_at_speed_into_the_water(preset):
    r = stress.body_drop(preset)
    assert r["escaped"] == 0 and not r["nan"] and r["passed"], r
    assert r["max_speed"] >= 8.0  # the stone really hit at speed
    assert r["value"] < 0.3  # under water at the end


@pytest.mark.parametrize("preset", PRESETS)
def test_overpacked_start_relaxes_without_exploding(preset):
    r = stress.overpacked(preset)
    assert r["passed"], r
    assert r["value"] < 5.0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured 2026-12-13: wcsph mechanical energy rose 2.6% "
                   "above its start over 20,000 steps (960 particles, 12.3 s; 3.0% before the "
                   "walls' viscosity); open in issue 8")
@pytest.mark.parametrize("preset", ["wcsph"])
def test_long_slosh_conserves_mass_and_never_gains_energy(preset):
    r = stress.slosh_long(preset)
    assert r["passed"], r


URDF = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "urdf")


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(preset=st.sampled_from(PRESETS),
       lo=st.tuples(*[st.floats(0.05, 0.45)] * 3),
       size=st.tuples(*[st.floats(0.1, 0.4)] * 3),
       vel=st.tuples(*[st.floats(-6.0, 6.0)] * 3),
       obstacle=st.sampled_from([None, "sphere.urdf", "cylinder.urdf", "ramp.urdf"]),
       restitution=st.floats(0.0, 1.0))
def test_random_scenes_keep_every_invariant(preset, lo, size, vel, obstacle, restitution):
    hi = tuple(min(a + b, 0.95) for a, b in zip(lo, size))
    P = FluidParams.from_preset(preset, spacing=0.05, height=0.5)
    sim = Simulation(P, [(lo, hi, vel)], domain=stress.DOMAIN)
    sim.add_collider(os.path.join(URDF, "closed_tank.urdf"), restitution=restitution)
    if obstacle:
        sim.add_collider(os.path.join(URDF, obstacle), position=(0.5, 0.5, 0.05))
    n0, m0 = sim.state.n, sim.mass0
    while sim.state.steps < 150:
        sim.step()
    s = sim.state
    assert s.n == n0 and s.mass * s.n == m0
    assert np.array_equal(np.sort(s.ids), np.arange(n0))
    assert np.isfinite(s.x).all() and np.isfinite(s.v).all()
    assert sim.escaped == 0
    sim.close()
