"""Throughput of the fluid core: a block of N particles falling freely under gravity.

    python benchmarks/core.py [--particles N] [--preset P] [--threads T] [--steps S]
                              [--repeats R] [--no-reorder] [--full-lists] [--compare-lists]
                              [--json]

Compile time is measured apart (the first step); the figure is the median over ``repeats``
timed runs of ``steps`` steps each, at the solver's own stable step. Prints microseconds per
particle-step per phase and, with ``--json``, one JSON object as the last line.

``--full-lists`` runs on full neighbour lists instead of half lists (each pair once, scattered
to j). ``--compare-lists`` times both, alternating ``repeats`` times in this process, and
prints each pair's ratio (full time / half time) and their median.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


from sph_bullet.bench import measure  # noqa: E402  (one implementation)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=100_000)
    ap.add_argument("--preset", default="wcsph", choices=["seed", "wcsph", "dfsph"])
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-reorder", action="store_true")
    ap.add_argument("--full-lists", action="store_true")
    ap.add_argument("--compare-lists", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.compare_lists:
        return compare_lists(a)
    r = measure(a.particles, a.preset, a.threads, a.steps, a.repeats, not a.no_reorder,
                half=not a.full_lists)
    print(f"{r['preset']}: {r['particles']} particles, {r['threads']} threads: "
          f"{r['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s "
          f"({r['us_per_particle_step']:.3f} us/particle-step), first step {r['first_step_s']:.2f} s")
    for k, v in sorted(r["phases"].items(), key=lambda kv: -kv[1]):
        print(f"  {k:<12} {v:8.4f} us/particle-step")
    if a.json:
        print(json.dumps(r))


def compare_lists(a):
    """Full against half neighbour lists, alternating in this process (one timed run each,
    ``repeats`` times): the ratios of full to half time per particle-step."""
    ratios, runs = [], {True: [], False: []}
    for _ in range(a.repeats):
        for half in (False, True):
            r = measure(a.particles, a.preset, a.threads, a.steps, 1, not a.no_reorder,
                        half=half)
            runs[half].append(r["us_per_particle_step"])
        ratios.append(runs[False][-1] / runs[True][-1])
    out = {"preset": a.preset, "particles": a.particles, "us_full": runs[False],
           "us_half": runs[True], "ratios": ratios, "median_ratio": statistics.median(ratios)}
    print(f"{a.preset}, {a.particles} particles: full/half time per particle-step "
          f"{', '.join(f'{q:.2f}' for q in ratios)}; median {out['median_ratio']:.2f}")
    if a.json:
        print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
