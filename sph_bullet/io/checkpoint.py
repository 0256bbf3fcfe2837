"""Checkpoints: the whole state of a run in one ``.npz`` file, written atomically.

A checkpoint holds what the next step reads: the particle arrays (in their current, reordered
order, so the neighbour lists and parallel sums come out the same), time, step count and the last
step size, the Leapfrog's previous acceleration (and a transport velocity's ``v~ - v``), the positions kept neighbour lists were
built at (``fluid.neighbor_skin``: the resumed run rebuilds the same lists from them), the poses and velocities of kinematic colliders
and dynamic bodies, the escape count, and the run's bookkeeping (next recording frame, density
error sums), and the emitters' and sinks' book (their layers and counts: the particle count
may differ from the scene's). A run resumed from it reproduces the uninterrupted run bit for bit with the same
thread count (``tests/test_checkpoint.py``) and the same Numba cache state: a kernel compiled
in the process and the same kernel loaded from the cache differ in round-off (measured: the
walls' lookup by 7e-16; they are different machine code, docs/performance.md, "Numba's
cache follows the sources"); with dynamic bodies PyBullet's contact warm-start cache is not
restored, so body contacts agree to solver tolerance only.

The scene file's content hash is stored; resuming with a different scene is a usage error.
A file that is missing, truncated or not a checkpoint is a ``ConfigError`` naming it.
"""
from __future__ import annotations

import hashlib
import json
import os
import zipfile

import numpy as np

from ..fluid.params import ConfigError

FORMAT = "sph_bullet-checkpoint-1"


def scene_digest(path: str | None) -> str:
    if not path or not os.path.isfile(path):
        return ""
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()[:16]


PARTICLE_ARRAYS = ("x", "v", "a", "rho", "p", "ids")


def _contents(sim, extra: dict | None = None) -> tuple[dict, dict]:
    """(meta, arrays) of ``sim`` now: what a checkpoint holds (arrays are not copied)."""
    s = sim.state
    meta = {"format": FORMAT, "t": s.t, "steps": s.steps, "dt_prev": s.dt_prev,
            "mass": s.mass, "escaped": sim.escaped, "n": s.n,
            "substep_warned": sim.fluid.substep_warned,
            "scene": getattr(sim, "scene_digest", ""), "extra": extra or {},
            "sources": sim.sources_state() if (sim.emitters or sim.sinks) else None}
    arrays = {k: getattr(s, k) for k in PARTICLE_ARRAYS}
    arrays.update(a_prev=sim.fluid.a_prev, bodies=sim.rigid_state())
    x_built = sim.fluid.kept_lists_at()
    if x_built is not None:
        arrays["x_built"] = x_built
    if sim.fluid.dv_transport.shape[0]:  # a transport velocity's v~ - v (``fluid.transport``)
        arrays["v_transport"] = sim.fluid.dv_transport
    return meta, arrays


def _apply(sim, meta: dict, arrays: dict):
    """Put (meta, arrays) from ``_contents`` back into ``sim`` (with emitters or sinks, a
    particle count other than the scene's, and their book)."""
    if meta.get("sources") is not None or arrays["x"].shape[0] != sim.state.n:
        sim.set_sources_state(meta.get("sources"), arrays)
    s = sim.state
    for k in PARTICLE_ARRAYS:
        getattr(s, k)[:] = arrays[k]
    sim.fluid.a_prev[:] = arrays["a_prev"]
    if "v_transport" in arrays and arrays["v_transport"].shape == sim.fluid.dv_transport.shape:
        sim.fluid.dv_transport[:] = arrays["v_transport"]
    s.t, s.steps, s.dt_prev = float(meta["t"]), int(meta["steps"]), float(meta["dt_prev"])
    sim.escaped = int(meta["escaped"])
    sim.fluid.substep_warned = bool(meta["substep_warned"])
    sim.set_rigid_state(arrays["bodies"])
    sim.fluid.restore_lists(arrays.get("x_built"))


def save(path: str, sim, extra: dict | None = None) -> str:
    """Write ``sim``'s state (and ``extra`` run bookkeeping, JSON-able) to ``path``."""
    meta, arrays = _contents(sim, extra)
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise ConfigError(f"--checkpoint: directory {d} does not exist")
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        with open(tmp, "wb") as f:
            np.savez(f, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise ConfigError(f"--checkpoint: cannot write {path}: {e.strerror or e}") from None
    return path


def read(path: str) -> tuple[dict, dict]:
    """(meta, arrays) of a checkpoint file; a clear ConfigError when it is not one."""
    if not os.path.isfile(path):
        raise ConfigError(f"--resume: checkpoint not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            arrays = {k: z[k] for k in z.files if k != "meta"}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError,
            json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"--resume: {path} is not a readable checkpoint "
                          f"({type(e).__name__})") from None
    if meta.get("format") != FORMAT:
        raise ConfigError(f"--resume: {path} is not a sph_bullet checkpoint")
    need = PARTICLE_ARRAYS + ("a_prev", "bodies")
    missing = [k for k in need if k not in arrays]
    if missing:
        raise ConfigError(f"--resume: {path} lacks {', '.join(missing)} (truncated?)")
    n = int(meta["n"])
    if arrays["x"].shape != (n, 3) or not np.isfinite(arrays["x"]).all():
        raise ConfigError(f"--resume: {path} holds a damaged particle state")
    return meta, arrays


def restore(path: str, sim) -> dict:
    """Load the checkpoint at ``path`` into ``sim`` (built from the same scene); returns the
    run bookkeeping saved with it."""
    meta, z = read(path)
    digest = getattr(sim, "scene_digest", "")
    if meta["scene"] and digest and meta["scene"] != digest:
        raise ConfigError(f"--resume: {path} was written for a different scene file")
    s = sim.state
    if int(meta["n"]) != s.n and not (sim.emitters or sim.sinks):
        raise ConfigError(f"--resume: {path} holds {meta['n']} particles, the scene {s.n}")
    _apply(sim, meta, z)
    return meta["extra"]


def snapshot(sim):
    """An in-memory copy of what ``save`` writes (taken every few steps by the CLI, so a
    failure can still save the last good state)."""
    meta, arrays = _contents(sim)
    return meta, {name: arr.copy() for name, arr in arrays.items()}


def restore_snapshot(sim, snap):
    _apply(sim, *snap)
