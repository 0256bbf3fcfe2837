"""Rigid bodies in the water, two-way coupled with PyBullet (issue 7).

Buoyancy is never added by hand: a body feels only the reaction of the wall terms the particles
feel from it (pressure, its hydrostatic continuation, the walls' viscosity) and the contact
impulses, so the tests below check physics that has to emerge.

Tolerances:
- Archimedes: draft within 5% of rho_body / rho0 (the issue's figure) for a box 10 spacings
  across; the study (``sph-bullet sweep``) shows how the error grows for smaller boxes.
- Momentum: what the bodies receive equals what the fluid loses within 1% (it is exact to
  round-off by construction; 1% is the issue's figure).
- Drift: over 2 s after release a floating box must stay within 5% of its edge (10 mm) of
  where it was let go (measured 0.3-10 mm for boxes of 4-10 spacings; this one 6.7 mm on
  2026-12-25, 5.5-7.7 mm when every step is shortened by 1e-9 to 1e-3 of itself: the drift
  breaks a symmetry, a chaotic figure, and steps changed by up to 1e-4 of themselves at
  random, as a split of the whole run into equal steps would, spread it to 6.8-16.5 mm).
"""
import os

import numpy as np
import pybullet as pb
import pytest

from sph_bullet.tools.cli import main
from sph_bullet.fluid.params import ConfigError, FluidParams
from sph_bullet.simulation import Simulation
from sph_bullet.tools.sweep import case_geometry, sweep, table

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMALL = os.path.join(ROOT, "tests", "data", "sweep_small.toml")
URDF = os.path.join(ROOT, "urdf")


@pytest.fixture(scope="module")
def study():
    """The small tank's study: 0.5, 0.9, 1.1 and 2 rho0, boxes 10 spacings across (floaters
    2 s after release, sinkers 1 s: a sinker's mean draft over its last second exceeds 1)."""
    out = {}
    for ratios, duration in (((0.5, 0.9), 2.6), ((1.1, 2.0), 1.6)):
        rep = sweep(SMALL, densities=ratios, sizes=(10,), workers=2, duration=duration)
        print(table(rep))
        out.update({r["ratio"]: r for r in rep["cases"]})
    return out


def test_half_density_box_floats_at_half_its_height(study):
    r = study[0.5]
    assert r["outcome"] == "float"
    assert abs(r["archimedes_error"]) <= 0.05, r
    assert r["draft"] == pytest.approx(0.5, rel=0.05)


def test_box_of_twice_the_density_sinks_to_the_floor(study):
    r = study[2.0]
    assert r["outcome"] == "sink" and r["on_floor"], r


def test_nine_tenths_floats_eleven_tenths_sinks(study):
    assert study[0.9]["outcome"] == "float", study[0.9]
    assert study[1.1]["outcome"] == "sink", study[1.1]


def test_floating_box_does_not_drift(study):
    r = study[0.5]
    assert r["drift"] < 0.05 * r["edge"], r


@pytest.mark.parametrize("preset,walls", [("wcsph", "hydrostatic"), ("wcsph", "consistent"),
                                          ("dfsph", "consistent")])
def test_momentum_balance_body_and_fluid(preset, walls):
    """Zero gravity, a block of water at 1 m/s thrown at a free sphere: the impulse the sphere
    received (PyBullet's momentum of it) equals minus the fluid's change of momentum, for
    either wall form (``fluid.wall_pressure``)."""
    P = FluidParams.from_preset(preset, spacing=0.02, height=0.2, wall_pressure=walls)
    sim = Simulation(P, [((0.0, 0.0, 0.0), (0.16, 0.2, 0.2), (1.0, 0.0, 0.0))],
                     gravity=(0.0, 0.0, 0.0), domain=((-1, -1, -1), (2, 2, 2)))
    body = sim.add_body(os.path.join(URDF, "sphere.urdf"), position=(0.3, 0.1, 0.1),
                        scale=0.5, density=800.0)
    m_body = sim.bodies[0].mass
    p_fluid0 = sim.state.mass * sim.state.v.sum(axis=0)
    for _ in range(600):
        sim.step()
    lv, _ = pb.getBaseVelocity(body.body, physicsClientId=sim.client)
    p_body = m_body * np.asarray(lv)
    dp_fluid = sim.state.mass * sim.state.v.sum(axis=0) - p_fluid0
    assert p_body[0] > 0.02 * np.linalg.norm(p_fluid0)  # the water really hit it
    assert np.linalg.norm(p_body + dp_fluid) <= 0.01 * np.linalg.norm(p_body)
    assert np.allclose(sim.impulse_total[0], p_body, rtol=0.01, atol=1e-9)
    sim.close()


def test_held_body_feels_archimedes_force():
    """A box held half submerged in settled water: the fluid's vertical force on it, averaged
    over 0.6 s, is rho0 g V_submerged within 5% (measured +2.9%; +18% with the walls mirroring
    the particle's own pressure, ``fluid.wall_pressure = "mirror"``)."""
    from conftest import held_box_force
    force, expected = held_box_force(FluidParams.from_preset("wcsph", spacing=0.02, height=0.2))
    assert force == pytest.approx(expected, rel=0.05)


def test_sweep_cli_json_and_plot(tmp_path, capsys):
    code = main(["sweep", SMALL, "--densities", "2.5", "--sizes", "4", "--duration", "0.5",
                 "--workers", "1", "--json", "--plot", str(tmp_path)])
    assert code == 0
    import json
    rep = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    (case,) = rep["cases"]
    assert case["ratio"] == 2.5 and case["size"] == 4 and case["expected"] == "sink"
    assert os.path.isfile(rep["plot"]) and os.path.getsize(rep["plot"]) > 1000


def test_sweep_on_a_dask_cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        rep = sweep(SMALL, dask=cluster.scheduler_address, densities=(0.5, 2.5), sizes=(4,),
                    duration=0.3)
    assert [(c["ratio"], c["size"]) for c in rep["cases"]] == [(0.5, 4.0), (2.5, 4.0)]
    assert all(c["particles"] > 0 for c in rep["cases"])


@pytest.mark.parametrize("args, message", [
    (["--densities", "0.5,-1"], "--densities"),
    (["--sizes", "40"], "does not fit"),
    (["--workers", "0"], "--workers"),
    (["--dask", "tcp://127.0.0.1:9"], "Dask scheduler"),
])
def test_sweep_bad_input_exit_2(args, message, capsys):
    assert main(["sweep", SMALL, "--duration", "0.1"] + args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_sweep_needs_a_sweep_table(capsys):
    assert main(["sweep", os.path.join(ROOT, "scenes", "box.toml")]) == 2
    assert "[sweep]" in capsys.readouterr().err


def test_case_geometry_rejects_a_box_that_does_not_fit():
    from sph_bullet.io.config import load_scene
    with pytest.raises(ConfigError, match="half the tank"):
        case_geometry(load_scene(SMALL), 0.5, 0.9 * 0.44 / 0.02)


def test_body_bad_density_and_missing_urdf(tmp_path, capsys):
    bad = open(os.path.join(ROOT, "scenes", "float.toml")).read().replace(
        "density = 500.0", "density = -5.0")
    p = tmp_path / "bad.toml"
    p.write_text(bad.replace("../urdf/", os.path.join(URDF, "") ))
    assert main(["run", str(p), "--duration", "0.01", "--out", ""]) == 2
    assert "body[0].density" in capsys.readouterr().err


def test_fluid_inside_a_body_is_removed_at_the_start():
    P = FluidParams.from_preset("wcsph", spacing=0.02, height=0.2)
    sim = Simulation(P, [((0, 0, 0), (0.4, 0.4, 0.2))])
    n0 = sim.state.n
    sim.add_body(os.path.join(URDF, "cube.urdf"), position=(0.21, 0.21, 0.155), density=500.0)
    # the cube (0.1 m, faces between lattice planes) covers 5 x 5 x 5 lattice sites
    assert n0 - sim.state.n == 125
    assert sim.walls.row.shape == (1,) and sim.walls._d.shape[1] == sim.state.n
    sim.step()  # the query gives the cube, which the water touches, its row
    assert sim.walls.d.shape == (1, sim.state.n) and sim.walls.row[0] == 0
    assert sim.n0 == sim.state.n and sim.mass0 == pytest.approx(sim.state.n * sim.state.mass)
    sim.close()


def test_bodies_in_the_recording(tmp_path, capsys):
    """The float scene recorded: each body's pose every frame, its geometry, and its force."""
    from sph_bullet.io.recorder import read_column, read_particles
    out = tmp_path / "float.rrd"
    code = main(["run", os.path.join(ROOT, "scenes", "float.toml"), "--duration", "0.1",
                 "--out", str(out), "--json"])
    assert code == 0
    times, _ = read_particles(str(out))
    for name in ("box", "ball"):  # bodies/<body>/<link>: the URDFs' one link is "base"
        t, tr = read_column(str(out), f"bodies/{name}/base", "translation")
        assert len(t) == len(times) >= 5
        assert np.allclose(t, times)
        t, f = read_column(str(out), f"stats/force/{name}/base", "scalars")
        assert len(t) == len(times) and all(np.isfinite(np.ravel(f)))
    _, tr = read_column(str(out), "bodies/box/base", "translation")
    assert np.allclose(np.ravel(tr[0]), [0.4, 0.3, 0.2], atol=1e-6)  # held where it was put
