"""The peer's side of ``peer_dam_break.py``: SPlisHSPlasH's own DamBreakModel at particle radius
0.01 m, run by its Python wheel on this machine, with the same figures.

    pip install pysplishsplash        # in a separate environment is fine (not a dependency)
    python benchmarks/splishsplash_peer.py [--radius 0.01] [--duration 1.0] [--every 40] [--json]

Reads the ``DamBreakModel.json`` the wheel ships, sets ``particleRadius`` and ``stopAt``, runs
it headless (DFSPH, volume-map walls, its CFL: 0.4 particle diameters per step at the fastest
particle, as ours) and reports wall time, steps, mean time step, particles, microseconds per
particle-step (the steps alone: the volume maps' setup is reported apart, as our wall grids
are built before ``peer_dam_break.py`` starts its clock), and every ``--every`` steps the
largest speed (and the 99.9th percentile) with
where it is, to compare the flow's fast spray with ours. The wall time includes the Python
callback that samples the speeds (about 1 s in 150 s at 118k particles, every 40 steps).

The wheel bundles a libGLdispatch that crashes against the system's libGLX on import (a null
call in ``__glDispatchInit``); this script re-runs itself with the wheel's own GL libraries
preloaded when that is needed.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile
import time


def _wheel_libs():
    import importlib.util
    spec = importlib.util.find_spec("pysplishsplash")
    if spec is None:
        sys.exit("splishsplash_peer: pysplishsplash is not installed (pip install pysplishsplash)")
    libs = os.path.join(os.path.dirname(spec.origin), "pysplishsplash.libs")
    return spec, sorted(glob.glob(os.path.join(libs, "libGLdispatch-*.so*"))
                        + glob.glob(os.path.join(libs, "libGLX-*.so*")))


def _scene(radius: float, duration: float, out_dir: str) -> str:
    """The wheel's DamBreakModel with our radius and duration, next to its models."""
    root = sys.prefix  # the wheel installs its data beside the interpreter (bin/data/Scenes)
    found = glob.glob(os.path.join(root, "bin", "data", "Scenes", "DamBreakModel.json")) or \
        glob.glob(os.path.join(root, "**", "Scenes", "DamBreakModel.json"), recursive=True)
    if not found:
        sys.exit(f"splishsplash_peer: no DamBreakModel.json under {root}")
    with open(found[0]) as f:
        scene = json.load(f)
    scene["Configuration"]["particleRadius"] = radius
    scene["Configuration"]["stopAt"] = duration
    for body in scene.get("RigidBodies", []):  # model paths are relative to the scene file
        body["geometryFile"] = os.path.normpath(os.path.join(os.path.dirname(found[0]),
                                                             body["geometryFile"]))
    path = os.path.join(out_dir, "DamBreakModel_peer.json")
    with open(path, "w") as f:
        json.dump(scene, f, indent=1)
    return path


def run(radius: float, duration: float, every: int) -> dict:
    import numpy as np
    import pysplishsplash as sph

    out_dir = tempfile.mkdtemp(prefix="splishsplash_")
    scene = _scene(radius, duration, out_dir)
    base = sph.Exec.SimulatorBase()
    base.init(["splishsplash_peer", "--no-gui", "--no-cache", "--output-dir", out_dir, scene],
              "splishsplash_peer")
    trace, steps, last = [], [0], {}

    def sample():
        steps[0] += 1
        fm = sph.Simulation.getCurrent().getFluidModel(0)
        tm = sph.TimeManager.getCurrent()
        n = fm.numActiveParticles()
        last.update(n=n, t=tm.getTime())  # (the simulation is gone once run returns)
        last.setdefault("first", time.perf_counter())  # setup (volume maps) ends before it
        if steps[0] % every:
            return
        v = np.array([fm.getVelocity(i) for i in range(n)])
        speed = np.linalg.norm(v, axis=1)
        k = int(np.argmax(speed))
        trace.append({"t": tm.getTime(), "dt": tm.getTimeStepSize(), "v_max": float(speed[k]),
                      "v_p999": float(np.quantile(speed, 0.999)),
                      "at": [round(float(c), 3) for c in fm.getPosition(k)]})

    base.setTimeStepCB(sample)
    t0 = time.perf_counter()
    base.run()
    wall = time.perf_counter() - t0
    n, t_end = last["n"], last["t"]
    # the steps alone, as peer_dam_break.py times ours (its wall grids are built before): the
    # first step's end to the last's, scaled to all the steps
    setup = last["first"] - t0
    wall = (t0 + wall - last["first"]) * steps[0] / max(steps[0] - 1, 1)
    from importlib.metadata import version
    return {"peer": "SPlisHSPlasH " + version("pysplishsplash"), "radius": radius,
            "particles": n, "sim_time": t_end, "steps": steps[0], "wall_time": wall,
            "setup_and_first_step_s": setup,
            "wall_per_sim_second": wall / t_end, "mean_dt": t_end / steps[0],
            "us_per_particle_step": wall * 1e6 / (n * steps[0]), "trace": trace}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", type=float, default=0.01)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--every", type=int, default=40, help="sample the speeds every N steps")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    _spec, libs = _wheel_libs()
    if libs and not os.environ.get("SPLISHSPLASH_PRELOADED"):
        env = dict(os.environ, SPLISHSPLASH_PRELOADED="1",
                   LD_PRELOAD=" ".join(libs + [os.environ.get("LD_PRELOAD", "")]).strip())
        sys.exit(subprocess.call([sys.executable, os.path.abspath(__file__)]
                                 + (sys.argv[1:] if argv is None else list(argv)), env=env))
    r = run(a.radius, a.duration, a.every)
    for row in r["trace"]:
        print(f"t {row['t']:.4f} s  dt {row['dt']:.2e} s  v_max {row['v_max']:.2f} m/s  "
              f"p99.9 {row['v_p999']:.2f} m/s  at {row['at']}")
    print(f"{r['peer']}: {r['particles']} particles, {r['wall_per_sim_second']:.1f} s wall per "
          f"simulated s, {r['steps']} steps (mean dt {r['mean_dt']:.2e} s), "
          f"{r['us_per_particle_step']:.2f} us/particle-step", flush=True)
    if a.json:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
