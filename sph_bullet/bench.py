"""``sph-bullet bench``: throughput of the fluid core per preset, particle count and threads.

Medians of repeated runs, the first (compiling) step apart; phases in microseconds per
particle-step. ``--quick`` (10k particles, 1 and 2 threads) finishes in well under a minute.
"""
from __future__ import annotations

import time

import numba
import numpy as np

from .params import FluidParams
from .solver import FluidSolver
from .state import FluidState, sample_block


def measure(particles=100_000, preset="wcsph", threads=None, steps=20, repeats=3,
            reorder=True, spacing=0.02):
    old = numba.get_num_threads()
    if threads:
        numba.set_num_threads(threads)
    try:
        side = round(particles ** (1 / 3))
        ext = side * spacing
        P = FluidParams.from_preset(preset, spacing=spacing, height=ext, dt=0.0,
                                    cfl=0.4 if preset == "dfsph" else 0.2)
        x = sample_block([0, 0, 0], [ext, ext, ext], spacing)
        st = FluidState.from_positions(x, P.rest_density * spacing**3, P.rest_density)
        f = FluidSolver(P, st)
        f.reorder_particles = reorder
        t0 = time.perf_counter()
        f.step(f.plan()[0])
        first = time.perf_counter() - t0
        runs, phases = [], []
        for _ in range(repeats):
            f.timer.reset()
            t0 = time.perf_counter()
            for _ in range(steps):
                f.step(f.plan()[0])
            runs.append(time.perf_counter() - t0)
            phases.append(f.timer.per_particle_step_us(steps * st.n))
        med = float(np.median(runs))
        k = int(np.argsort(runs)[len(runs) // 2])
        return {"name": f"{preset}-{st.n}-{numba.get_num_threads()}t", "preset": preset,
                "particles": int(st.n), "threads": numba.get_num_threads(), "steps": steps,
                "repeats": repeats, "reorder": reorder,
                "particle_steps_per_s": steps * st.n / med,
                "us_per_particle_step": med * 1e6 / (steps * st.n),
                "pairs_per_s": f.grid.pairs * steps / med, "first_step_s": first,
                "phases": {a: round(b, 4) for a, b in phases[k].items()}}
    finally:
        numba.set_num_threads(old)


def run_bench(quick=False, echo=True):
    sizes = [10_000] if quick else [10_000, 100_000, 1_000_000]
    threads = sorted({1, numba.config.NUMBA_NUM_THREADS})
    cases = []
    for n in sizes:
        for preset in ("seed", "wcsph", "dfsph"):
            for t in threads:
                steps = 10 if n >= 1_000_000 else 20
                r = measure(n, preset, t, steps=steps, repeats=3 if not quick else 2)
                cases.append(r)
                if echo:
                    print(f"{r['name']:<22} {r['particle_steps_per_s'] / 1e6:6.2f} M "
                          f"particle-steps/s  {r['us_per_particle_step']:.3f} us/particle-step "
                          f" " + " ".join(f"{k}={v:.3f}" for k, v in r["phases"].items()))
    base = next((c for c in cases if c["preset"] == "wcsph" and c["threads"] == 1), None)
    if base:
        for c in cases:
            c["speed_vs_wcsph_1_thread"] = c["particle_steps_per_s"] / base["particle_steps_per_s"]
    return {"cases": cases, "quick": quick}
