"""The ``sph-bullet`` command line: run, play, bench, validate, sweep.

Exit codes: 0 done, 2 bad input (one clear line on stderr), 1 a failure during the run (one
clear line; the last good state is saved as a checkpoint and the recording is flushed), 130
interrupted (a checkpoint is written and the recording so far is flushed and stays playable).
With ``--json`` the last line of stdout is one JSON object.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings


class UsageError(Exception):
    pass


def _fail(code: int, msg: str):
    print(f"sph-bullet: error: {msg}", file=sys.stderr)
    return code


def _checkpoint_path(a, scene, rec_path) -> str:
    """Where a checkpoint goes: --checkpoint, else beside the recording or in the working
    directory, named after the scene."""
    if a.checkpoint:
        return a.checkpoint
    base = os.path.splitext(rec_path)[0] if rec_path else scene.name
    return base + ".ckpt.npz"


class _Interrupt:
    """SIGINT sets a flag the step loop reads between steps, so the checkpoint written on
    Ctrl-C holds a whole step, never half of one. A second Ctrl-C interrupts at once."""

    def __init__(self):
        self.hit = False

    def __enter__(self):
        import signal
        self._old = signal.getsignal(signal.SIGINT)

        def handler(signum, frame):
            if self.hit:
                raise KeyboardInterrupt
            self.hit = True
        try:
            signal.signal(signal.SIGINT, handler)
        except ValueError:  # not the main thread: keep the default behaviour
            self._old = None
        return self

    def __exit__(self, *exc):
        import signal
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def cmd_run(a) -> int:
    from .realtime import Pacer
    from ..io import checkpoint
    from ..io.config import load_scene
    from ..simulation import Simulation, SimulationError

    scene = load_scene(a.scene, duration=a.duration, out=a.out)
    if a.checkpoint_every is not None and not a.checkpoint_every > 0:
        raise UsageError(f"--checkpoint-every: must be a positive number of seconds, "
                         f"got {a.checkpoint_every}")
    rec_path = scene.output.rerun
    ckpt_path = _checkpoint_path(a, scene, rec_path)
    if a.checkpoint:
        d = os.path.dirname(os.path.abspath(a.checkpoint))
        if not os.path.isdir(d) or not os.access(d, os.W_OK):
            raise UsageError(f"--checkpoint: cannot write into {d}")
    client = view = None
    if a.gui:
        from ..world.gui import GuiUnavailable, ParticleView, open_gui
        try:
            client = open_gui()
        except GuiUnavailable as e:
            raise UsageError(str(e)) from None
    sim = Simulation.from_scene(scene, client=client)
    if a.gui:
        view = ParticleView(client)
    book = {"next_frame": 0.0, "max_err": 0.0, "mean_err_sum": 0.0, "n_err": 0,
            "next_ckpt": a.checkpoint_every or math.inf}
    if a.resume:
        book.update(checkpoint.restore(a.resume, sim))
        if a.checkpoint_every:
            book["next_ckpt"] = sim.state.t + a.checkpoint_every
    recorder = None
    live = None
    if a.connect:
        from ..io.recorder import viewer_reachable
        if not viewer_reachable(a.connect):
            raise UsageError(f"--connect: no Rerun viewer or server answers at {a.connect}")
        live = a.connect
    elif a.live:
        live = "spawn"
    if rec_path or live:
        from ..io.recorder import Recorder
        try:
            out = scene.output
            recorder = Recorder(rec_path, scene.name, live, (out.surface_cube, out.surface_iso)
                                if out.surface else None, out.volumes)
        except OSError as e:
            raise UsageError(f"output: {e}") from None
    frame_dt = 1.0 / scene.output.fps
    show = sys.stdout.isatty() and not a.json
    bar = None
    if show:
        from tqdm import tqdm
        bar = tqdm(total=scene.duration, initial=sim.state.t, unit="s", unit_scale=False,
                   desc=scene.name, bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s sim "
                                               "[{elapsed}<{remaining}{postfix}]")
    wall0 = time.perf_counter()
    pacer = Pacer(sim.state.t, paced=a.realtime)
    frames_logged = [0, 0.0]  # the recorder's frames and its surfaces' seconds
    next_view = 0.0  # simulated time of the GUI's next drawing
    dt_used = 0.0
    interrupted = False
    written = None
    last_good = None  # (state snapshot, bookkeeping) every 20 steps, for a failure
    try:
        with _Interrupt() as stop:
            if recorder:
                recorder.geometry(sim.colliders)
            while sim.state.t < scene.duration - 1e-12:
                if stop.hit:
                    interrupted = True
                    break
                if recorder and sim.state.t >= book["next_frame"] - 1e-12:
                    with sim.timer("recording"):
                        recorder.frame(sim, dt_used)
                    book["next_frame"] += frame_dt
                if view and sim.state.t >= next_view - 1e-12:
                    view.draw(sim.state.x, sim.state.v)
                    next_view = sim.state.t + frame_dt
                if sim.state.steps % 20 == 0:
                    last_good = (checkpoint.snapshot(sim), dict(book))
                t0 = sim.state.t
                dt_used = sim.step(scene.duration - sim.state.t)
                me, mx = sim.density_error()
                book["max_err"] = max(book["max_err"], mx)
                book["mean_err_sum"] += me
                book["n_err"] += 1
                if sim.state.t >= book["next_ckpt"] - 1e-12:
                    written = checkpoint.save(ckpt_path, sim, book)
                    book["next_ckpt"] += a.checkpoint_every
                pacer.pace(sim.state.t)
                if bar:
                    bar.update(sim.state.t - t0)
                    bar.set_postfix_str(f"{pacer.factor(sim.state.t):.2f}x real time, "
                                        f"{sim.state.n} particles, step {sim.state.steps}")
            if recorder and not interrupted:
                recorder.frame(sim, dt_used)
    except KeyboardInterrupt:
        interrupted = True
    except SimulationError as e:
        msg = str(e)
        if last_good is not None:
            checkpoint.restore_snapshot(sim, last_good[0])
            written = checkpoint.save(ckpt_path, sim, last_good[1])
            msg += f"; last good state (t = {sim.state.t:.4g} s) saved to {written}"
        if recorder:
            recorder.close()
            msg += f"; recording so far in {rec_path}"
            recorder = None
        raise SimulationError(msg) from None
    finally:
        if bar:
            bar.close()
        if recorder:
            frames_logged[:] = [recorder.frames, recorder.surface_s]
            recorder.close()
    if interrupted or a.checkpoint:
        written = checkpoint.save(ckpt_path, sim, book)
    recorder_frames = frames_logged[0]
    wall = time.perf_counter() - wall0
    rtf = pacer.factor(sim.state.t)
    import numpy as np
    mean_err, _ = sim.density_error()
    summary = {
        "scene": scene.name, "preset": scene.fluid.preset, "particles": sim.state.n,
        "steps": sim.state.steps, "sim_time": round(sim.state.t, 9), "wall_time": wall,
        "escaped": sim.escaped, "nan": bool(not np.isfinite(sim.state.x).all()),
        "mean_density_error": mean_err, "max_density_error": book["max_err"],
        "mean_density_error_run": book["mean_err_sum"] / max(book["n_err"], 1),
        "recording": rec_path, "colliders": len(sim.colliders),
        "closest_point_queries": sim.colliders.queries,
        "phases_s": {k: round(v, 4) for k, v in sim.timer.seconds.items()},
        "interrupted": interrupted, "checkpoint": written, "resumed_from": a.resume,
        "emitted": sim.emitted, "drained": sim.drained, "mass_book": sim.mass_book(),
        "volumes": {v[0]: sim.water_in(v[1], v[2]) for v in scene.output.volumes},
        "live": live, "frames": recorder_frames,
        "surface_ms_per_frame": (1e3 * frames_logged[1] / max(recorder_frames, 1)
                                 if scene.output.surface else None),
        "realtime": a.realtime, "realtime_factor": rtf, "waited_s": pacer.waited,
    }
    if a.json:
        print(json.dumps(summary))
    else:
        print(f"{scene.name}: {sim.state.n} particles, {sim.state.steps} steps, "
              f"{sim.state.t:.3f} s simulated in {wall:.1f} s; escaped {sim.escaped}; "
              f"density error mean {mean_err:.2%} max {book['max_err']:.2%}"
              + (f"; recording {rec_path}" if rec_path else "")
              + (f"; checkpoint {written}" if written else ""))
    sim.close()
    if view:
        from ..world.gui import close_gui
        close_gui(client)
    if a.realtime and rtf < 0.99 and sim.state.t > pacer.t0:
        print(f"sph-bullet: --realtime: slower than real time, {rtf:.2f}x ({1 / rtf:.1f}x "
              f"the wall time of the simulated {sim.state.t - pacer.t0:.3g} s)",
              file=sys.stderr)
    if interrupted:
        print(f"sph-bullet: interrupted at t = {sim.state.t:.4g} s; resume with --resume "
              f"{written}", file=sys.stderr)
    return 130 if interrupted else 0


def cmd_play(a) -> int:
    if not os.path.isfile(a.recording):
        raise UsageError(f"recording not found: {a.recording}")
    from ..io.recorder import play, summary
    try:
        s = summary(a.recording)
    except Exception as e:  # noqa: BLE001 - any decoding failure means a corrupt file
        raise UsageError(f"{a.recording}: not a readable Rerun recording ({e})") from None
    if a.summary:
        if a.json:
            print(json.dumps(s))
        else:
            print(f"{a.recording}: {s['frames']} frames, {s['particles']} particles, "
                  f"t = {s['t_start']:.3f} .. {s['t_end']:.3f} s")
        return 0
    return play(a.recording)


def cmd_snapshot(a) -> int:
    from .snapshot import snapshot
    inst = snapshot(a.recording, a.time, a.out, elev=a.elev, azim=a.azim, surface=a.surface)
    info = {"recording": a.recording, "time": inst.t, "particles": int(len(inst.x)),
            "shapes": len(inst.shapes), "out": a.out}
    print(json.dumps(info) if a.json else
          f"{a.out}: {a.recording} at t = {inst.t:.3f} s, {len(inst.x)} particles, "
          f"{len(inst.shapes)} shapes")
    return 0


def cmd_bench(a) -> int:
    from .bench import run_bench
    result = run_bench(quick=a.quick)
    if a.json:
        print(json.dumps(result))
    return 0


def cmd_validate(a) -> int:
    from .validate import CASES, run_cases
    for c in a.cases:
        if c not in CASES:
            raise UsageError(f"unknown validation case {c!r}; choose from {', '.join(CASES)}")
    if a.plot:
        os.makedirs(a.plot, exist_ok=True)
    result = run_cases(a.cases or list(CASES), plot_dir=a.plot, full=a.full,
                       presets=a.preset or None)
    if a.json:
        print(json.dumps(result))
    return 0 if result["passed"] else 1


def _numbers(text: str, what: str):
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if not vals or any(not (math.isfinite(v) and v > 0) for v in vals):
        raise UsageError(f"{what}: expected positive numbers, got {text!r}")
    return vals


def cmd_sweep(a) -> int:
    from .sweep import plot, sweep, table
    if not os.path.isfile(a.scene):
        raise UsageError(f"scene file not found: {a.scene}")
    if a.workers is not None and a.workers < 1:
        raise UsageError(f"--workers: must be at least 1, got {a.workers}")
    report = sweep(a.scene, workers=a.workers, dask=a.dask,
                   densities=_numbers(a.densities, "--densities") if a.densities else None,
                   sizes=_numbers(a.sizes, "--sizes") if a.sizes else None,
                   duration=_numbers(str(a.duration), "--duration")[0] if a.duration else None)
    if a.plot:
        report["plot"] = plot(report, a.plot)
    if a.json:
        print(json.dumps(report, default=lambda v: None))
    else:
        print(table(report))
    return 0


def build_parser():
    ap = argparse.ArgumentParser(prog="sph-bullet", description="SPH water for PyBullet scenes")
    ap.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="simulate a scene file")
    r.add_argument("scene")
    r.add_argument("--duration", type=float)
    r.add_argument("--out", help="recording path (.rrd); '' for none")
    r.add_argument("--json", action="store_true")
    r.add_argument("--checkpoint", metavar="FILE",
                   help="write checkpoints here (at the end, every --checkpoint-every seconds, "
                        "on Ctrl-C and on failure)")
    r.add_argument("--checkpoint-every", type=float, metavar="S",
                   help="simulated seconds between checkpoints")
    r.add_argument("--resume", metavar="FILE", help="continue from a checkpoint")
    r.add_argument("--live", action="store_true",
                   help="stream the run to a Rerun viewer it spawns (needs a display)")
    r.add_argument("--connect", metavar="URL",
                   help="stream the run to a running Rerun viewer or server "
                        "(rerun+http://HOST:PORT/proxy); the .rrd is still written")
    r.add_argument("--gui", action="store_true",
                   help="PyBullet's GUI with the particles drawn (needs a display; drag a "
                        "body with the mouse; best with --realtime)")
    r.add_argument("--realtime", action="store_true",
                   help="pace the run to the wall clock (never faster; says when slower)")
    p = sub.add_parser("play", help="open a recording in the Rerun viewer")
    p.add_argument("recording")
    p.add_argument("--summary", action="store_true", help="print frames, particles, time span")
    p.add_argument("--json", action="store_true")
    n = sub.add_parser("snapshot", help="a PNG of a recording at one instant (headless)")
    n.add_argument("recording")
    n.add_argument("--time", type=float, required=True, help="simulated time, s")
    n.add_argument("--out", required=True, help="the PNG to write")
    n.add_argument("--elev", type=float, default=22.0, help="view elevation, degrees")
    n.add_argument("--azim", type=float, default=-60.0, help="view azimuth, degrees")
    n.add_argument("--surface", action="store_true",
                   help="draw the water's surface (a recording made with [output] surface)")
    n.add_argument("--json", action="store_true")
    b = sub.add_parser("bench", help="throughput and per-phase profile")
    b.add_argument("--quick", action="store_true")
    b.add_argument("--json", action="store_true")
    v = sub.add_parser("validate", help="physics checks against references")
    v.add_argument("cases", nargs="*", help="cases to run (default: all)")
    v.add_argument("--preset", action="append", choices=["seed", "wcsph", "dfsph"])
    v.add_argument("--full", action="store_true", help="full resolution (slow)")
    v.add_argument("--json", action="store_true")
    v.add_argument("--plot", metavar="DIR")
    w = sub.add_parser("sweep", help="sink or float: bodies over densities and sizes")
    w.add_argument("scene", help="a scene with a [sweep] table (scenes/sink_or_float.toml)")
    w.add_argument("--json", action="store_true")
    w.add_argument("--plot", metavar="DIR", help="write a PNG of the study here")
    w.add_argument("--workers", type=int, help="parallel processes (default: the scene's)")
    w.add_argument("--dask", metavar="ADDRESS", help="run the cases on a Dask scheduler")
    w.add_argument("--densities", metavar="R,R,..", help="density ratios (override the scene)")
    w.add_argument("--sizes", metavar="N,N,..", help="sizes in spacings (override the scene)")
    w.add_argument("--duration", type=float, help="simulated seconds per case")
    for s in (r, p, n, b, v, w):
        s.add_argument("--debug", action="store_true", help="show tracebacks")
    return ap


def main(argv=None) -> int:
    from ..fluid.params import ConfigError
    from ..simulation import SimulationError

    ap = build_parser()
    a = ap.parse_args(argv)
    warnings.simplefilter("once", RuntimeWarning)
    warnings.showwarning = lambda msg, cat, *rest, **kw: print(
        f"sph-bullet: warning: {msg}", file=sys.stderr)
    try:
        return {"run": cmd_run, "play": cmd_play, "snapshot": cmd_snapshot, "bench": cmd_bench,
                "validate": cmd_validate, "sweep": cmd_sweep}[a.cmd](a)
    except (ConfigError, UsageError) as e:
        if a.debug:
            raise
        return _fail(2, str(e))
    except (SimulationError, RuntimeError, OSError) as e:
        if a.debug:
            raise
        return _fail(1, str(e))
    except KeyboardInterrupt:
        return _fail(130, "interrupted")


if __name__ == "__main__":
    sys.exit(main())
