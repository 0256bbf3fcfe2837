"""Throughput of the fluid core: a block of N particles falling freely under gravity.

    python benchmarks/core.py [--particles N] [--preset P] [--threads T] [--steps S]
                              [--repeats R] [--no-reorder] [--json]

Compile time is measured apart (the first step); the figure is the median over ``repeats``
timed runs of ``steps`` steps each, at the solver's own stable step. Prints microseconds per
particle-step per phase and, with ``--json``, one JSON object as the last line.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def measure(particles=100_000, preset="wcsph", threads=None, steps=20, repeats=3,
            reorder=True, spacing=0.02):
    import numba
    import numpy as np

    from sph_bullet import FluidParams, FluidSolver, FluidState, sample_block

    if threads:
        numba.set_num_threads(threads)
    side = round(particles ** (1 / 3))
    ext = side * spacing
    P = FluidParams.from_preset(preset, spacing=spacing, height=ext, dt=0.0,
                                cfl=0.2 if preset != "dfsph" else 0.4)
    x = sample_block([0, 0, 0], [ext, ext, ext], spacing)
    st = FluidState.from_positions(x, P.rest_density * spacing**3, P.rest_density)
    f = FluidSolver(P, st)
    f.reorder_particles = reorder
    t0 = time.perf_counter()
    f.step(f.plan()[0])
    compile_s = time.perf_counter() - t0
    runs, phases = [], []
    for _ in range(repeats):
        f.timer.reset()
        t0 = time.perf_counter()
        for _ in range(steps):
            dt, _n = f.plan()
            f.step(dt)
        runs.append(time.perf_counter() - t0)
        phases.append(f.timer.per_particle_step_us(steps * st.n))
    med = float(np.median(runs))
    k = int(np.argsort(runs)[len(runs) // 2])
    return {
        "preset": preset, "particles": int(st.n), "threads": numba.get_num_threads(),
        "steps": steps, "repeats": repeats, "reorder": reorder,
        "particle_steps_per_s": steps * st.n / med,
        "us_per_particle_step": med * 1e6 / (steps * st.n),
        "pairs_per_s": f.grid.pairs * steps / med,
        "first_step_s": compile_s,
        "phases": {k2: round(v, 4) for k2, v in phases[k].items()},
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=100_000)
    ap.add_argument("--preset", default="wcsph", choices=["seed", "wcsph", "dfsph"])
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-reorder", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = measure(a.particles, a.preset, a.threads, a.steps, a.repeats, not a.no_reorder)
    print(f"{r['preset']}: {r['particles']} particles, {r['threads']} threads: "
          f"{r['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s "
          f"({r['us_per_particle_step']:.3f} us/particle-step), first step {r['first_step_s']:.2f} s")
    for k, v in sorted(r["phases"].items(), key=lambda kv: -kv[1]):
        print(f"  {k:<12} {v:8.4f} us/particle-step")
    if a.json:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
