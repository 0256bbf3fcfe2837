"""Per-kernel time of the peer dam break's step, from one state of its flow.

``python benchmarks/peer_kernels.py [--preset dfsph] [--at 0.35] [--steps 20] [--repeats 2]
[--spacing S] [--set KEY=VALUE] [--json]``

Runs ``scenes/peer_dam_break.toml`` (``peer_dam_break.scene_for``) to ``--at`` seconds, keeps
that state (``checkpoint.snapshot``), then times ``--steps`` steps from it ``--repeats`` times,
and every Numba kernel the step calls on its own: each dispatcher of the package's modules is
wrapped for the run (and put back after), once a first step has compiled (or loaded) them all
and an untimed run of the steps from the state has grown the neighbour lists' width to what
they need (the width is the lists', not the state's: without it the first repeat alone would
rebuild a list that outgrew its width). Prints, per repeat, the step's wall time and each
kernel's, in ms a step, with its calls a step; ``--json`` prints them as the last line.

This is how the per-kernel figures of the peer's step in ``docs/performance.md`` were measured
(t = 0.35 s: the column has collapsed and the front runs along the floor). To compare two
variants of a kernel, time them alternating in one process on such a state: on a shared machine
the speed drifts between processes by more than most changes.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from peer_dam_break import fluid_sets, scene_for  # noqa: E402
from sph_bullet.io import checkpoint  # noqa: E402
from sph_bullet.fluid.params import ConfigError  # noqa: E402
from sph_bullet.simulation import Simulation  # noqa: E402
from sph_bullet.tools.roofline import KernelWrap  # noqa: E402


class KernelTimes(KernelWrap):
    """Wraps every Numba dispatcher of ``roofline.MODULES`` to add its wall time and calls to
    ``seconds`` and ``calls`` (by name); ``restore`` puts the dispatchers back."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self.calls = defaultdict(int)
        super().__init__()

    def _wrap(self, key, fn):
        def timed(*args):
            t0 = time.perf_counter()
            out = fn(*args)
            self.seconds[key] += time.perf_counter() - t0
            self.calls[key] += 1
            return out
        return timed

    def reset(self):
        self.seconds.clear()
        self.calls.clear()


def measure(preset: str = "dfsph", at: float = 0.35, steps: int = 20, repeats: int = 2,
            spacing: float | None = None, fluid: dict | None = None) -> dict:
    """The figures of the module doc: ``{"particles", "at", "steps", "repeats": [{"step_ms",
    "kernels": {name: {"ms", "calls"}}}]}``, kernels by time, per step."""
    sim = Simulation.from_scene(scene_for(preset, spacing, **(fluid or {})))
    try:
        while sim.state.t < at - 1e-12:
            sim.step(at - sim.state.t)
        sim.step()  # every kernel compiled (or loaded) before the timing
        snap = checkpoint.snapshot(sim)
        for _ in range(steps):  # the lists' width grown to what the steps need (module doc)
            sim.step()
        timer = KernelTimes()
        try:
            out = []
            for _ in range(repeats):
                checkpoint.restore_snapshot(sim, snap)
                timer.reset()
                t0 = time.perf_counter()
                for _ in range(steps):
                    sim.step()
                wall = time.perf_counter() - t0
                kernels = {k: {"ms": 1e3 * v / steps, "calls": timer.calls[k] / steps}
                           for k, v in sorted(timer.seconds.items(), key=lambda kv: -kv[1])}
                out.append({"step_ms": 1e3 * wall / steps, "kernels": kernels})
        finally:
            timer.restore()
        return {"preset": preset, "particles": sim.state.n, "at": at, "steps": steps,
                "repeats": out}
    finally:
        sim.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="dfsph")
    ap.add_argument("--at", type=float, default=0.35, help="the state's time, s")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--spacing", type=float, default=None, help="override (default 0.02 m)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a [fluid] key of the scene, its value in TOML (repeatable)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.steps < 1 or a.repeats < 1 or a.at < 0:
        ap.error("--steps and --repeats must be at least 1, --at at least 0")
    try:
        r = measure(a.preset, a.at, a.steps, a.repeats, a.spacing, fluid_sets(ap, a.set))
    except ConfigError as e:
        ap.error(str(e))
    for k, rep in enumerate(r["repeats"]):
        total = sum(v["ms"] for v in rep["kernels"].values())
        print(f"repeat {k + 1}: {rep['step_ms']:.1f} ms a step ({r['particles']} particles, "
              f"t = {r['at']} s), kernels {total:.1f} ms")
        for name, v in rep["kernels"].items():
            print(f"  {name:28s} {v['ms']:8.3f} ms  x{v['calls']:.2f}")
    if a.json:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
