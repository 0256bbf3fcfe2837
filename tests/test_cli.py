"""Scenes, the CLI and recordings: every shipped scene runs; bad input gets exit code 2."""
import glob
import json
import os

import numpy as np
import pytest

from sph_bullet.tools.cli import main
from sph_bullet.io.config import load_scene
from sph_bullet.io.recorder import Recorder, read_particles, summary
from sph_bullet.simulation import Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = sorted(p for p in glob.glob(os.path.join(ROOT, "scenes", "*.toml"))
                if "peer_" not in p)


def _run_json(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr().out.strip().splitlines()
    return code, json.loads(out[-1])


@pytest.mark.parametrize("scene", SCENES, ids=os.path.basename)
def test_every_shipped_scene_runs(scene, capsys):
    code, s = _run_json(capsys, "run", scene, "--duration", "0.1", "--out", "", "--json")
    assert code == 0
    assert s["escaped"] == 0 and s["nan"] is False
    assert s["particles"] > 0 and s["sim_time"] == pytest.approx(0.1)
    for key in ("scene", "particles", "steps", "sim_time", "wall_time", "escaped", "nan",
                "mean_density_error", "max_density_error", "recording"):
        assert key in s


def test_peer_scene_parses_with_its_size():
    sc = load_scene(os.path.join(ROOT, "scenes", "peer_dam_break.toml"))
    assert sc.n_particles == 117_649 and sc.fluid.preset == "dfsph"  # 49^3, as SPlisHSPlasH


def test_recording_reads_back_what_was_simulated(tmp_path, capsys):
    path = str(tmp_path / "dam.rrd")
    sc = load_scene(os.path.join(ROOT, "scenes", "dam_break.toml"), duration=0.05)
    sim = Simulation.from_scene(sc)
    rec = Recorder(path, sc.name)
    rec.geometry(sim.colliders)
    snaps = []
    while sim.state.t < 0.05 - 1e-12:
        rec.frame(sim, 0.0)
        snaps.append((sim.state.t, sim.state.x[sim.state.order_by_id()].copy()))
        for _ in range(20):
            sim.step(0.05 - sim.state.t)
    rec.close()
    times, pos = read_particles(path)
    assert len(times) == len(snaps)
    for (t, x), tr, p in zip(snaps, times, pos):
        assert tr == pytest.approx(t, abs=1e-9)
        # stored as float32: agreement to float32 round-off of metre-scale positions
        np.testing.assert_allclose(p, x, atol=1e-6)
    s = summary(path)
    assert s["frames"] == len(snaps) and s["particles"] == sim.state.n
    assert main(["play", path, "--summary"]) == 0


def test_cli_writes_recording(tmp_path, capsys):
    out = str(tmp_path / "box.rrd")
    code, s = _run_json(capsys, "run", os.path.join(ROOT, "scenes", "left_wall.toml"),
                        "--duration", "0.06", "--out", out, "--json")
    assert code == 0 and s["recording"] == out
    code = main(["play", out, "--summary", "--json"])
    info = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0 and info["frames"] == 4 and info["particles"] == s["particles"]


GOOD = """
name = "t"
duration = 0.05
[domain]
min = [-0.1, -0.1, -0.1]
max = [1.1, 1.1, 1.5]
[fluid]
preset = "wcsph"
spacing = 0.05
[[fluid.block]]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.3, 0.3]
[[collider]]
urdf = "URDF/box_tank.urdf"
"""

BAD = {
    "misspelt key": (("spacing = 0.05", "spaceing = 0.05"), "did you mean 'spacing'"),
    "unknown top key": (('name = "t"', 'name = "t"\nfoo = 1'), "foo: unknown key"),
    "wrong type": (("spacing = 0.05", 'spacing = "big"'), "fluid.spacing"),
    "negative spacing": (("spacing = 0.05", "spacing = -0.05"), "fluid.spacing"),
    "restitution out of range": (('box_tank.urdf"', 'box_tank.urdf"\nrestitution = 1.5'),
                                 "collider[0].restitution"),
    "zero density": (("spacing = 0.05", "spacing = 0.05\nrest_density = 0.0"),
                     "fluid.rest_density"),
    "block outside domain": (("max = [0.3, 0.3, 0.3]", "max = [0.3, 0.3, 3.0]"),
                             "outside the domain"),
    "missing urdf": (("box_tank.urdf", "no_such_tank.urdf"), "file not found"),
    "too many particles": (("spacing = 0.05", "spacing = 0.0005"), "exceed the limit"),
    "unknown preset": (('preset = "wcsph"', 'preset = "wcsp"'), "did you mean 'wcsph'"),
    "not toml": (("[domain]", "[domain"), "not valid TOML"),
    "flag not a boolean": (("spacing = 0.05", "spacing = 0.05\nwarm_start = 3"),
                           "fluid.warm_start: must be true, false or a share"),
    "divergence tolerance out of range": (("spacing = 0.05",
                                           "spacing = 0.05\ndivergence_tolerance = 0.5"),
                                          "fluid.divergence_tolerance"),
    "contact distance out of range": (("spacing = 0.05", "spacing = 0.05\ncontact_distance = 0"),
                                      "fluid.contact_distance: must lie in [0.1, 1]"),
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_scene_gets_clear_error_and_exit_2(kind, tmp_path, capsys):
    (old, new), expect = BAD[kind]
    text = GOOD.replace("URDF", os.path.join(ROOT, "urdf")).replace(old, new, 1)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    code = main(["run", str(p), "--out", ""])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and expect in err
    assert str(p) in err or "bad.toml" in err or kind == "missing urdf"


def test_malformed_urdf_and_missing_mesh(tmp_path, capsys):
    (tmp_path / "broken.urdf").write_text("<robot><link name='a'>")
    (tmp_path / "nomesh.urdf").write_text(
        "<robot name='x'><link name='a'><collision><geometry><mesh filename='gone.obj'/>"
        "</geometry></collision></link></robot>")
    for urdf, expect in (("broken.urdf", "malformed URDF"), ("nomesh.urdf", "gone.obj")):
        text = GOOD.replace("URDF/box_tank.urdf", str(tmp_path / urdf))
        p = tmp_path / "s.toml"
        p.write_text(text)
        assert main(["run", str(p), "--out", ""]) == 2
        assert expect in capsys.readouterr().err


def test_unwritable_output_path(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(GOOD.replace("URDF", os.path.join(ROOT, "urdf")))
    assert main(["run", str(p), "--out", str(tmp_path / "no" / "dir" / "x.rrd")]) == 2
    assert "output" in capsys.readouterr().err


def test_corrupt_recording(tmp_path, capsys):
    p = tmp_path / "junk.rrd"
    p.write_bytes(b"not a recording at all")
    assert main(["play", str(p), "--summary"]) == 2
    assert "junk.rrd" in capsys.readouterr().err


def test_violent_throw_loses_no_particle(tmp_path, capsys):
    # a block thrown at 5 m/s into the tank, 2 s simulated: nothing escapes, nothing is lost
    text = GOOD.replace("URDF", os.path.join(ROOT, "urdf")).replace("duration = 0.05",
                                                                     "duration = 2.0")
    text = text.replace("max = [0.3, 0.3, 0.3]", "max = [0.3, 0.3, 0.3]\nvelocity = [5.0, 3.0, 0.0]")
    text = text.replace("box_tank.urdf", "closed_tank.urdf")  # a lid: only tunnelling escapes
    p = tmp_path / "throw.toml"
    p.write_text(text)
    code, s = _run_json(capsys, "run", str(p), "--out", "", "--json")
    assert code == 0
    assert s["escaped"] == 0 and s["nan"] is False and s["particles"] == 216
