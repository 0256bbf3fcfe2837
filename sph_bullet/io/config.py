"""Scene files (TOML) parsed into frozen, validated configuration.

Paths are relative to the scene file; z is up; SI units. Every unknown key, wrong type or
out-of-range value is a ``ConfigError`` whose one-line message names the file and the key
(with the closest valid key for a misspelling); nothing runs on a half-valid scene.
See ``DESIGN.md`` ("Contracts") and the README for the format.
"""
from __future__ import annotations

import math
import os
import tomllib
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..fluid.params import ConfigError, FluidParams, suggest
from ..fluid.periodic import period
from ..fluid.state import block_counts

MAX_PARTICLES = 20_000_000  # about 1 KiB each: 20 GiB, the machine's memory


@dataclass(frozen=True)
class Block:
    min: tuple
    max: tuple
    velocity: tuple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class EmitterConfig:
    """``[[fluid.emitter]]``: a nozzle (``fluid.sources.Emitter``); ``rate`` (m^3/s) or
    ``volume`` (m^3), the other None."""
    position: tuple
    direction: tuple
    radius: float
    speed: float
    rate: float | None = None
    volume: float | None = None
    start: float = 0.0
    stop: float = math.inf


@dataclass(frozen=True)
class SinkConfig:
    """``[[fluid.sink]]``: a box that removes the particles inside it."""
    min: tuple
    max: tuple


@dataclass(frozen=True)
class Motion:
    """Prescribed motion of a kinematic collider: x(t) = x0 + A sin(2 pi f t) axis + u t, a
    sinusoid and a constant velocity ``velocity`` = u (m/s; e.g. a towed or sliding plate)."""
    axis: tuple = (1.0, 0.0, 0.0)
    amplitude: float = 0.0
    frequency: float = 0.0
    velocity: tuple = (0.0, 0.0, 0.0)

    def position(self, x0, t: float):
        """The base position at time ``t`` from ``x0`` (3,)."""
        ax = np.asarray(self.axis, float)
        ax = ax / (np.linalg.norm(ax) or 1.0)
        return (np.asarray(x0, float) + self.amplitude * math.sin(2 * math.pi * self.frequency * t)
                * ax + t * np.asarray(self.velocity, float))

    @property
    def moves(self) -> bool:
        return self.amplitude > 0 or any(self.velocity)


@dataclass(frozen=True)
class JointMotion:
    """A scripted joint (by the URDF's joint name): its position follows
    ``q(t) = position + amplitude sin(2 pi frequency t + phase)`` (rad, or m for a prismatic
    joint). A static body's joint is set to ``q(0)``; a kinematic body's is set every step
    (``resetJointState``, with the velocity ``q'(t)``); a dynamic body's is driven there by a
    position motor of at most ``force`` (N m or N) with PyBullet's ``positionGain``
    ``position_gain`` (a travelling wave along an eel: one joint after another, the phase
    falling by 2 pi / joints-per-wavelength).

    ``start`` > 0 (s) holds the joint at ``position`` until then, and the oscillation then
    grows in over one period, its amplitude times ``r = 3 u^2 - 2 u^3`` of ``u = f (t - start)``
    (a motor asked to jump to a wave already under way would slam the link into the water):
    ``q(t) = position + r amplitude sin(2 pi f (t - start) + phase)``."""
    name: str
    position: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    force: float = 50.0
    position_gain: float = 0.5
    start: float = 0.0

    def target(self, t: float) -> tuple[float, float]:
        """(position, velocity) at simulated time ``t``."""
        w = 2.0 * math.pi * self.frequency
        if self.start > 0.0:
            if t <= self.start:
                return self.position, 0.0
            u = min(self.frequency * (t - self.start), 1.0)
            r, dr = 3 * u * u - 2 * u ** 3, (6 * u - 6 * u * u) * self.frequency
            arg = w * (t - self.start) + self.phase
            return (self.position + r * self.amplitude * math.sin(arg),
                    self.amplitude * (r * w * math.cos(arg) + dr * math.sin(arg)))
        arg = w * t + self.phase
        return (self.position + self.amplitude * math.sin(arg),
                self.amplitude * w * math.cos(arg))


@dataclass(frozen=True)
class Placed:
    """What a [[collider]] and a [[body]] share (``_placed`` reads it): the URDF, a name, the
    pose (position m, orientation roll/pitch/yaw or a quaternion), the URDF scale and the
    contact parameters (restitution c_R in [0, 1], Coulomb friction), the links that are
    parts and the scripted joints."""
    urdf: str
    name: str = ""
    position: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0)
    scale: float = 1.0
    restitution: float = 0.0
    friction: float = 0.0
    links: tuple | None = None  # link names that are parts (None: every link with shapes)
    joints: tuple = ()  # JointMotion per scripted joint


@dataclass(frozen=True)
class ColliderConfig(Placed):
    penetration_only: bool = False
    kinematic: bool = False
    mode: str = "cached"
    motion: Motion | None = None


@dataclass(frozen=True)
class BodyConfig(Placed):
    density: float = 500.0
    mass: str = ""  # "urdf": the URDF's own inertial (else mass from the density)
    fixed_base: bool = False  # the base held in place (a mounted robot), its links free
    velocity: tuple = (0.0, 0.0, 0.0)
    angular_velocity: tuple = (0.0, 0.0, 0.0)
    hold: float = 0.0  # s: kept at its initial pose until then (the water settles around it)


@dataclass(frozen=True)
class SweepConfig:
    """The sink-or-float study (``sph-bullet sweep``): one run per (density ratio, size).

    densities  body density / rho0
    sizes      box edge in particle spacings
    urdf       the body (a unit-scaled box: its size is set by ``scale``), default cube.urdf
    center     (x, y) of the body, m; its initial draft is Archimedes' (floaters) or just
               submerged (sinkers), held for ``hold`` s while the water settles
    duration   simulated seconds per case
    workers    parallel processes (0: one per two cores)
    """
    densities: tuple = (0.25, 0.5, 0.75, 0.9, 1.1, 1.5, 2.5)
    sizes: tuple = (2.0, 4.0, 6.0, 8.0, 10.0)
    urdf: str = ""
    center: tuple = (0.0, 0.0)
    hold: float = 0.6
    duration: float = 3.0
    workers: int = 0


@dataclass(frozen=True)
class OutputConfig:
    rerun: str | None = None
    fps: float = 50.0
    surface: bool = False  # log fluid/surface (a Mesh3D per frame, ``io.surface``)
    surface_cube: float = 0.75  # its marching-cubes cell, particle radii
    surface_iso: float = 0.6  # its iso value of the colour field
    volumes: tuple = ()  # (name, min, max): the water in these boxes, stats/volume/<name>


@dataclass(frozen=True)
class SceneConfig:
    name: str
    path: str
    duration: float
    gravity: tuple
    domain_min: tuple
    domain_max: tuple
    fluid: FluidParams
    blocks: tuple
    colliders: tuple = ()
    bodies: tuple = ()
    output: OutputConfig = field(default_factory=OutputConfig)
    collider_resolution: float = 0.0
    settle: float = 0.0  # s: the fluid's gravity is ramped in over this time (0: at once)
    sweep: SweepConfig | None = None
    emitters: tuple = ()
    sinks: tuple = ()
    periodic: tuple = (False, False, False)  # the domain's axes that wrap (``fluid.periodic``)

    @property
    def n_particles(self) -> int:
        return int(sum(np.prod(block_counts(b.min, b.max, self.fluid.spacing))
                       for b in self.blocks))


class _Reader:
    def __init__(self, path):
        self.path = path

    def err(self, key, msg):
        return ConfigError(f"{self.path}: {key}: {msg}")

    def check_keys(self, table, valid, prefix):
        for k in table:
            if k not in valid:
                where = f"{prefix}.{k}" if prefix else k
                raise self.err(where, f"unknown key{suggest(k, valid)}")

    def tables(self, data, key, valid, prefix=""):
        """(``key[k]``, table) for each ``[[key]]`` table, its keys checked against ``valid``."""
        name = f"{prefix}.{key}" if prefix else key
        raw = data.get(key, [])
        if not isinstance(raw, list):
            raise self.err(name, f"use [[{name}]] tables")
        for k, t in enumerate(raw):
            pre = f"{name}[{k}]"
            if not isinstance(t, dict):
                raise self.err(pre, "must be a table")
            self.check_keys(t, valid, pre)
            yield pre, t

    def _value(self, table, key, prefix, default):
        """(where, value, given): the key's dotted name and value; a missing key without a
        default is an error."""
        where = f"{prefix}.{key}" if prefix else key
        if key not in table:
            if default is None:
                raise self.err(where, "missing (required)")
            return where, default, False
        return where, table[key], True

    def number(self, table, key, prefix, default=None, lo=None, hi=None, strict_lo=False):
        where, v, given = self._value(table, key, prefix, default)
        if not given:
            return default
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(where, f"must be a number, got {type(v).__name__} {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.err(where, f"must be finite, got {v}")
        if lo is not None and (v < lo or (strict_lo and v == lo)):
            raise self.err(where, f"must be {'>' if strict_lo else '>='} {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            raise self.err(where, f"must be <= {hi:g}, got {v:g}")
        return v

    def vector(self, table, key, prefix, default=None, length=3, allow=(3,)):
        where, v, given = self._value(table, key, prefix, default)
        if not given:
            return tuple(default)
        if not isinstance(v, list) or len(v) not in allow or any(
                isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e)
                for e in v):
            raise self.err(where, f"must be a list of {' or '.join(map(str, allow))} finite "
                                  f"numbers, got {v!r}")
        return tuple(float(e) for e in v)

    def boolean(self, table, key, prefix, default=False):
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, bool):
            raise self.err(f"{prefix}.{key}", f"must be true or false, got {v!r}")
        return v

    def string(self, table, key, prefix, default=None, choices=None):
        where, v, given = self._value(table, key, prefix, default)
        if not given:
            return default
        if not isinstance(v, str):
            raise self.err(where, f"must be a string, got {v!r}")
        if choices and v not in choices:
            raise self.err(where, f"must be one of {', '.join(choices)}, got {v!r}"
                                  f"{suggest(v, choices)}")
        return v

    def file(self, table, key, prefix):
        """A file path relative to the scene file, or ``pybullet_data:NAME`` (pybullet's own
        assets, ``parts.resolve_urdf``)."""
        from ..world.parts import PYBULLET_DATA, resolve_urdf
        v = self.string(table, key, prefix)
        if v.startswith(PYBULLET_DATA):
            full = resolve_urdf(v)
            if not os.path.isfile(full):
                raise self.err(f"{prefix}.{key}", f"file not found: {v} (looked in {full})")
            return full
        full = v if os.path.isabs(v) else os.path.join(os.path.dirname(self.path), v)
        full = os.path.normpath(full)
        if not os.path.isfile(full):
            raise self.err(f"{prefix}.{key}", f"file not found: {v} (looked in {full})")
        return full


TOP_KEYS = ("name", "duration", "gravity", "domain", "fluid", "collider", "body", "output",
            "collider_resolution", "settle", "sweep")
SWEEP_KEYS = ("densities", "sizes", "urdf", "center", "hold", "duration", "workers")
COLLIDER_KEYS = ("urdf", "name", "position", "orientation", "scale", "restitution", "friction",
                 "penetration_only", "kinematic", "mode", "motion", "links", "joint")
BODY_KEYS = ("urdf", "name", "position", "orientation", "scale", "density", "mass", "velocity",
             "angular_velocity", "restitution", "friction", "hold", "links", "joint",
             "fixed_base")
JOINT_KEYS = ("name", "position", "amplitude", "frequency", "phase", "force", "position_gain",
              "start")


def _joints(R: _Reader, t: dict, pre: str) -> tuple:
    """The ``[[<pre>.joint]]`` tables: scripted joints (``JointMotion``)."""
    out = []
    for where, j in R.tables(t, "joint", JOINT_KEYS, pre):
        out.append(JointMotion(
            name=R.string(j, "name", where),
            position=R.number(j, "position", where, default=0.0),
            amplitude=R.number(j, "amplitude", where, default=0.0, lo=0.0),
            frequency=R.number(j, "frequency", where, default=0.0, lo=0.0),
            phase=R.number(j, "phase", where, default=0.0),
            force=R.number(j, "force", where, default=50.0, lo=0.0, strict_lo=True),
            position_gain=R.number(j, "position_gain", where, default=0.5, lo=0.0,
                                   strict_lo=True),
            start=R.number(j, "start", where, default=0.0, lo=0.0)))
    names = [j.name for j in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise R.err(f"{pre}.joint", f"joint {dup[0]!r} is scripted twice")
    return tuple(out)


def _links(R: _Reader, t: dict, pre: str):
    if "links" not in t:
        return None
    v = t["links"]
    if not isinstance(v, list) or not v or not all(isinstance(e, str) and e for e in v):
        raise R.err(f"{pre}.links", f"must be a non-empty list of link names, got {v!r}")
    return tuple(v)


def _sources(R: _Reader, raw_emitters, raw_sinks) -> tuple:
    """``[[fluid.emitter]]`` and ``[[fluid.sink]]`` tables, checked (positions and boxes
    against the domain in ``Simulation.add_emitter``)."""
    emitters, sinks = [], []
    for name, raw in (("emitter", raw_emitters), ("sink", raw_sinks)):
        if not isinstance(raw, list):
            raise R.err(f"fluid.{name}", f"must be an array of tables ([[fluid.{name}]])")
        for k, t in enumerate(raw):
            pre = f"fluid.{name}[{k}]"
            if not isinstance(t, dict):
                raise R.err(pre, "must be a table")
            if name == "sink":
                R.check_keys(t, ("min", "max"), pre)
                lo, hi = R.vector(t, "min", pre), R.vector(t, "max", pre)
                if any(a >= b for a, b in zip(lo, hi)):
                    raise R.err(pre, f"min {lo} must be below max {hi} on every axis")
                sinks.append(SinkConfig(lo, hi))
                continue
            R.check_keys(t, ("position", "direction", "radius", "speed", "rate", "volume",
                             "start", "stop"), pre)
            if ("rate" in t) == ("volume" in t):
                raise R.err(pre, "give either rate (m^3/s) or volume (m^3)")
            direction = R.vector(t, "direction", pre)
            if not any(direction):
                raise R.err(f"{pre}.direction", "must not be zero")
            positive = dict(lo=0.0, strict_lo=True)
            rate = R.number(t, "rate", pre, **positive) if "rate" in t else None
            volume = R.number(t, "volume", pre, **positive) if "volume" in t else None
            start = R.number(t, "start", pre, default=0.0, lo=0.0)
            stop = R.number(t, "stop", pre, default=math.inf, lo=start, strict_lo=True) \
                if "stop" in t else math.inf
            emitters.append(EmitterConfig(
                position=R.vector(t, "position", pre), direction=direction,
                radius=R.number(t, "radius", pre, **positive),
                speed=R.number(t, "speed", pre, **positive), rate=rate, volume=volume,
                start=start, stop=stop))
    return tuple(emitters), tuple(sinks)


def _placed(R: _Reader, t: dict, pre: str) -> dict:
    """The keys a [[collider]] and a [[body]] share: the URDF (``pybullet_data:NAME`` for
    pybullet's own assets), its name, pose, scale, the contact parameters, the links that are
    parts and the scripted joints."""
    return dict(
        urdf=R.file(t, "urdf", pre), name=R.string(t, "name", pre, default=""),
        links=_links(R, t, pre), joints=_joints(R, t, pre),
        position=R.vector(t, "position", pre, default=(0, 0, 0)),
        orientation=R.vector(t, "orientation", pre, default=(0, 0, 0), allow=(3, 4)),
        scale=R.number(t, "scale", pre, default=1.0, lo=0.0, strict_lo=True),
        restitution=R.number(t, "restitution", pre, default=0.0, lo=0.0, hi=1.0),
        friction=R.number(t, "friction", pre, default=0.0, lo=0.0))


def load_scene(path: str, duration: float | None = None, out: str | None = None) -> SceneConfig:
    """Parse and validate a scene file; ``duration``/``out`` override the file's values."""
    path = os.path.abspath(path)
    if not os.path.isfile(path):
        raise ConfigError(f"{path}: scene file not found")
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read: {e}") from None
    return scene_from_dict(data, path, duration, out)


def scene_from_dict(data: dict, path: str, duration=None, out=None) -> SceneConfig:
    R = _Reader(path)
    R.check_keys(data, TOP_KEYS, "")
    name = R.string(data, "name", "", default=os.path.splitext(os.path.basename(path))[0])
    dur = R.number(data, "duration", "", default=1.0, lo=0.0, strict_lo=True)
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigError(f"--duration: must be a positive number of seconds, got {duration}")
        dur = float(duration)
    gravity = R.vector(data, "gravity", "", default=(0.0, 0.0, -9.81))
    dom = data.get("domain", {})
    if not isinstance(dom, dict):
        raise R.err("domain", "must be a table with min and max")
    R.check_keys(dom, ("min", "max", "periodic"), "domain")
    dmin = R.vector(dom, "min", "domain")
    dmax = R.vector(dom, "max", "domain")
    if any(a >= b for a, b in zip(dmin, dmax)):
        raise R.err("domain", f"min {dmin} must be below max {dmax} on every axis")
    periodic = dom.get("periodic", [False, False, False])
    if not (isinstance(periodic, list) and len(periodic) == 3
            and all(isinstance(q, bool) for q in periodic)):
        raise R.err("domain.periodic", f"must be a list of 3 booleans (x, y, z), got "
                                       f"{periodic!r}")
    periodic = tuple(periodic)

    fl = data.get("fluid")
    if not isinstance(fl, dict):
        raise R.err("fluid", "missing [fluid] table")
    fl = dict(fl)
    preset = R.string(fl, "preset", "fluid", default="wcsph", choices=("seed", "wcsph", "dfsph"))
    raw_blocks = fl.pop("block", None)
    fl.pop("preset", None)
    emitters, sinks = _sources(R, fl.pop("emitter", []), fl.pop("sink", []))
    if not isinstance(raw_blocks, list) or not raw_blocks:
        raise R.err("fluid.block", "at least one [[fluid.block]] with min and max is required")
    blocks = []
    for k, b in enumerate(raw_blocks):
        pre = f"fluid.block[{k}]"
        if not isinstance(b, dict):
            raise R.err(pre, "must be a table")
        R.check_keys(b, ("min", "max", "velocity"), pre)
        lo, hi = R.vector(b, "min", pre), R.vector(b, "max", pre)
        if any(a >= c for a, c in zip(lo, hi)):
            raise R.err(pre, f"min {lo} must be below max {hi} on every axis")
        if any(a < d0 for a, d0 in zip(lo, dmin)) or any(c > d1 for c, d1 in zip(hi, dmax)):
            raise R.err(pre, f"block {lo}..{hi} lies outside the domain {dmin}..{dmax}")
        blocks.append(Block(lo, hi, R.vector(b, "velocity", pre, default=(0.0, 0.0, 0.0))))
    valid = FluidParams.settable()
    for k, v in fl.items():
        if k not in valid or k in ("preset", "height", "gravity"):
            raise R.err(f"fluid.{k}", f"unknown key{suggest(k, [x for x in valid if x not in ('height', 'gravity')])}")
        if isinstance(v, (list, dict)):
            raise R.err(f"fluid.{k}", f"must be a single value, got {v!r}")
    # the emitters' jets count as water too: their height and speed bound the flow's speed
    height = max([b.max[2] for b in blocks] + [e.position[2] for e in emitters]) - dmin[2]
    speed0 = max([math.sqrt(sum(c * c for c in b.velocity)) for b in blocks]
                 + [e.speed for e in emitters])
    g = math.sqrt(sum(c * c for c in gravity))
    # fastest expected flow: the fall from the top of the fluid plus the initial speed
    height_eq = height + speed0 * speed0 / (2 * g) if g > 0 else height
    try:
        with warnings.catch_warnings():
            if g == 0:  # its warnings on alpha are of still water under gravity: none here
                warnings.filterwarnings("ignore", message="fluid.(alpha|viscosity_model)",
                                        category=RuntimeWarning)
            fluid = FluidParams.from_preset(preset, height=max(height_eq, 1e-3),
                                            gravity=g or 9.81, **fl)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None
    except TypeError as e:
        raise ConfigError(f"{path}: fluid: {e}") from None

    colliders = []
    for pre, c in R.tables(data, "collider", COLLIDER_KEYS):
        motion = None
        if "motion" in c:
            m = c["motion"]
            if not isinstance(m, dict):
                raise R.err(f"{pre}.motion",
                            "must be a table {axis, amplitude, frequency, velocity}")
            R.check_keys(m, ("axis", "amplitude", "frequency", "velocity"), f"{pre}.motion")
            motion = Motion(R.vector(m, "axis", f"{pre}.motion", default=(1.0, 0.0, 0.0)),
                            R.number(m, "amplitude", f"{pre}.motion", default=0.0, lo=0.0),
                            R.number(m, "frequency", f"{pre}.motion", default=0.0, lo=0.0),
                            R.vector(m, "velocity", f"{pre}.motion", default=(0.0, 0.0, 0.0)))
        placed = _placed(R, c, pre)
        colliders.append(ColliderConfig(
            **placed,
            penetration_only=R.boolean(c, "penetration_only", pre),
            kinematic=(R.boolean(c, "kinematic", pre) or motion is not None
                       or any(j.amplitude > 0 for j in placed["joints"])),
            mode=R.string(c, "mode", pre, default="cached",
                          choices=("cached", "analytic", "direct")),
            motion=motion))
    bodies = []
    for pre, b in R.tables(data, "body", BODY_KEYS):
        mass = R.string(b, "mass", pre, default="", choices=("urdf",)) if "mass" in b else ""
        if mass and "density" in b:
            raise R.err(f"{pre}.mass", "give either mass = \"urdf\" or a density, not both")
        bodies.append(BodyConfig(
            **_placed(R, b, pre), mass=mass, fixed_base=R.boolean(b, "fixed_base", pre),
            density=R.number(b, "density", pre, default=500.0, lo=0.0, strict_lo=True),
            velocity=R.vector(b, "velocity", pre, default=(0, 0, 0)),
            angular_velocity=R.vector(b, "angular_velocity", pre, default=(0, 0, 0)),
            hold=R.number(b, "hold", pre, default=0.0, lo=0.0)))
    sweep = None
    if "sweep" in data:
        w = data["sweep"]
        if not isinstance(w, dict):
            raise R.err("sweep", "must be a table")
        R.check_keys(w, SWEEP_KEYS, "sweep")

        def positive_list(key, default):
            v = w.get(key, default)
            if (not isinstance(v, list) or not v or any(
                    isinstance(x, bool) or not isinstance(x, (int, float)) or not x > 0
                    for x in v)):
                raise R.err(f"sweep.{key}", f"must be a non-empty list of positive numbers, "
                                            f"got {v!r}")
            return tuple(float(x) for x in v)

        from ..world.parts import URDF_DIR
        urdf = R.file(w, "urdf", "sweep") if "urdf" in w else os.path.join(URDF_DIR, "cube.urdf")
        center = R.vector(w, "center", "sweep", default=(
            0.5 * (dmin[0] + dmax[0]), 0.5 * (dmin[1] + dmax[1])), length=2, allow=(2,))
        workers = R.number(w, "workers", "sweep", default=0, lo=0)
        if workers != int(workers):
            raise R.err("sweep.workers", f"must be a whole number, got {workers}")
        sweep = SweepConfig(densities=positive_list("densities", list(SweepConfig.densities)),
                            sizes=positive_list("sizes", list(SweepConfig.sizes)), urdf=urdf,
                            center=center, hold=R.number(w, "hold", "sweep", default=0.6, lo=0.0),
                            duration=R.number(w, "duration", "sweep", default=3.0, lo=0.0,
                                              strict_lo=True),
                            workers=int(workers))
    o = data.get("output", {})
    if not isinstance(o, dict):
        raise R.err("output", "must be a table")
    R.check_keys(o, ("rerun", "fps", "surface", "surface_cube", "surface_iso", "volume"),
                 "output")
    volumes = []
    raw = o.get("volume", [])
    if not isinstance(raw, list):
        raise R.err("output.volume", "must be an array of tables ([[output.volume]])")
    for k, t in enumerate(raw):
        pre = f"output.volume[{k}]"
        if not isinstance(t, dict):
            raise R.err(pre, "must be a table")
        R.check_keys(t, ("name", "min", "max"), pre)
        vname = R.string(t, "name", pre)
        lo, hi = R.vector(t, "min", pre), R.vector(t, "max", pre)
        if any(a >= b for a, b in zip(lo, hi)):
            raise R.err(pre, f"min {lo} must be below max {hi} on every axis")
        if vname in [v[0] for v in volumes] or not vname or "/" in vname:
            raise R.err(f"{pre}.name", f"must be a unique name without '/', got {vname!r}")
        volumes.append((vname, lo, hi))
    rr = R.string(o, "rerun", "output", default="") or None
    if rr and not os.path.isabs(rr):
        rr = os.path.join(os.path.dirname(path), rr)
    if out is not None:
        rr = out or None
    output = OutputConfig(rerun=rr, fps=R.number(o, "fps", "output", default=50.0, lo=0.0,
                                                 strict_lo=True),
                          surface=R.boolean(o, "surface", "output", default=False),
                          surface_cube=R.number(o, "surface_cube", "output", default=0.75,
                                                lo=0.0, strict_lo=True),
                          surface_iso=R.number(o, "surface_iso", "output", default=0.6,
                                               lo=0.0, hi=1.0, strict_lo=True),
                          volumes=tuple(volumes))
    res = R.number(data, "collider_resolution", "", default=0.0, lo=0.0)
    settle = R.number(data, "settle", "", default=0.0, lo=0.0)
    scene = SceneConfig(name=name, path=path, duration=dur, gravity=gravity, domain_min=dmin,
                        domain_max=dmax, fluid=fluid, blocks=tuple(blocks),
                        colliders=tuple(colliders), bodies=tuple(bodies), output=output,
                        collider_resolution=res, settle=settle, sweep=sweep,
                        emitters=emitters, sinks=sinks, periodic=periodic)
    try:  # the lists' reach, as the solver's grid (``FluidSolver``)
        period(dmin, dmax, periodic, fluid.h * (1.0 + fluid.neighbor_skin))
    except ValueError as e:
        raise R.err("domain.periodic", str(e)) from None
    n = scene.n_particles
    if n > MAX_PARTICLES:
        raise R.err("fluid.spacing", f"{n:,} particles exceed the limit of {MAX_PARTICLES:,} "
                                     f"(about 1 KiB of memory each); use a larger spacing")
    return scene
