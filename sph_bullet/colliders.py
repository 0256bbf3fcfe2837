"""PyBullet colliders: URDF bodies that answer the particles' closest-point queries.

PyBullet is the geometry oracle (``getClosestPoints`` of a sphere shape against a body, via
``collisionShapeA``/``collisionShapePositionA``, so no body is created per particle). The
answer for a particle, distance ``d`` of its centre to the surface, outward normal ``n`` and
surface velocity, fills ``walls.WallData``; contacts and the SPH wall terms use it.

Measured here (``benchmarks/colliders.py``): about 2-4 us per query, more than a whole SPH
particle-step, so:

- broad phase in Numba: only particles inside a collider's AABB plus the kernel support are
  candidates; a scene without colliders makes no query at all (``queries`` counts them);
- ``mode = "cached"`` (default for static and kinematic colliders): ``getClosestPoints`` is
  sampled once on a grid around the collider, in its body frame, and cached on disk keyed by
  the URDF's content, scale and resolution; each step looks it up in Numba. A new grid's node
  queries are split among forked processes (FORKED_NODES below: the peer's 8M-node tank
  85 -> 58 s on 2 cores);
- ``mode = "direct"``: the exact reference, one query per candidate particle per step.

A static mesh is loaded as a two-sided concave triangle mesh (``concave="yes"`` in the URDF, or
``GEOM_FORCE_CONCAVE_TRIMESH``), so a particle that crossed a thin wall would be pushed further
out; the step bound in ``integrate.stable_dt`` (no particle moves more than half its radius)
guarantees none crosses in one step.

Kinematic colliders (moved by the user with ``resetBasePositionAndOrientation``) are read back
each step; their velocity is the finite difference of their pose between steps.

Plugin behaviour: given a client id, this module uses it and only loads what it is asked to;
it never connects, resets or steps a world it was given.
"""
from __future__ import annotations

import hashlib
import math
import mmap
import os
import signal
import sys
import time
import warnings
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field

import numba
import numpy as np
import pybullet as pb

from .params import ConfigError
from .neighbors import particle_bounds
from .walls import (FAR, WallData, _trilinear_grid, broad_phase, cell_flags, lookup_grid,
                    mesh_sides, sph_distance)

# bump when the cached grid contents change (8: meshes signed by pseudo-normal; 9: the grid as
# the lookup reads it, float32 x fastest with its cell flags)
GRID_VERSION = 9
GRID_FIELDS = ("dist", "sdist", "normal", "flags")  # a cache entry: ``_save_grid``
CACHE_DIR = os.environ.get("SPH_BULLET_CACHE", os.path.join(os.path.expanduser("~"), ".cache",
                                                            "sph_bullet"))
# FORKED_NODES: a new collider's grid asks PyBullet once per node near its surface (12.6 us a
# node; 490,076 nodes for the dam break's tank at 12 mm, 8.2M for the peer's tank). PyBullet
# holds the GIL and has no batched query, so the nodes are split among forked copies of the
# process, each asking its own copy of the world (DIRECT clients only: the physics lives in
# the process). ``SPH_BULLET_GRID_WORKERS`` caps the processes (default: the CPUs this process
# may run on; 1 queries in this process only); fewer nodes than ``FORK_MIN_NODES`` are not
# worth a fork.
FORK_MIN_NODES = 20_000
# a child still running this many seconds (plus five times the parent's own share) after the
# parent finished its share is stopped and its share asked again in the parent
FORK_GRACE = 30.0


def grid_workers() -> int:
    """Processes that build a new collider's grid (FORKED_NODES): ``SPH_BULLET_GRID_WORKERS``,
    else the CPUs this process may run on."""
    raw = os.environ.get("SPH_BULLET_GRID_WORKERS", "").strip()
    if raw:
        try:
            value = int(raw)
        except ValueError:
            raise ConfigError(f"SPH_BULLET_GRID_WORKERS: expected a whole number of processes, "
                              f"got {raw!r}") from None
        if value < 1:
            raise ConfigError(f"SPH_BULLET_GRID_WORKERS: must be at least 1, got {value}")
        return value
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _stop(pid: int):
    """Kill and reap a forked grid worker (``ColliderSet._closest_nodes``)."""
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except OSError:
        pass


def quat_to_matrix(q) -> np.ndarray:
    return np.array(pb.getMatrixFromQuaternion(q), dtype=np.float64).reshape(3, 3)


def check_urdf(path: str, where: str) -> None:
    """Fail early with one clear line: the URDF or a mesh it names is missing or malformed."""
    if not os.path.isfile(path):
        raise ConfigError(f"{where}: URDF not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ConfigError(f"{where}: malformed URDF {path}: {e}") from None
    if root.tag != "robot":
        raise ConfigError(f"{where}: {path} is not a URDF (root element <{root.tag}>)")
    base = os.path.dirname(path)
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        if fn.startswith("package://"):
            continue
        full = fn if os.path.isabs(fn) else os.path.join(base, fn)
        if not os.path.isfile(full):
            raise ConfigError(f"{where}: mesh {fn!r} named in {path} not found")


LOOKUP_CHUNK = 1024  # particles per scheduling chunk of the grid lookup


def x_fastest(a: np.ndarray, dtype=None) -> np.ndarray:
    """``a`` (nx, ny, nz[, 3]) indexed as before, stored with x fastest (after a vector node's
    three components; then y, then z): a copy whose memory follows the particles' cell order
    (x fastest along rows of cells), so the particles of a row read the grid's node lines
    one after the other. With z fastest, the lookup of the peer dam break's tank (125k
    particles, 8M nodes) took 2.75 against 2.27 ms alone, with the same answers. ``dtype``
    converts in the same copy."""
    axes = _x_axes(a)
    return np.ascontiguousarray(a.transpose(axes), dtype=dtype).transpose(axes)


def _x_axes(a: np.ndarray) -> tuple:
    """The axes that turn an x-fastest grid into its C-contiguous storage and back."""
    return (2, 1, 0) if a.ndim == 3 else (2, 1, 0, 3)


@dataclass
class Shape:
    """One collision shape, for drawing: kind 'box' | 'sphere' | 'cylinder' | 'capsule' |
    'mesh', dims (half extents / radius, length / scale), mesh file, pose in the link frame."""

    kind: str
    dims: tuple
    mesh: str | None
    position: tuple
    orientation: tuple
    link: int


@dataclass
class Collider:
    """A PyBullet body the particles collide with.

    restitution       c_R in [0, 1]
    friction          Coulomb coefficient of the tangential velocity change (0: free slip)
    penetration_only  Kelager's variant: reflect only the velocity gained inside
    kinematic         pose is read back every step (the user moves it)
    dynamic           a two-way coupled rigid body (see ``bodies.py``)
    """

    name: str
    body: int
    client: int
    urdf: str
    restitution: float = 0.0
    friction: float = 0.0
    penetration_only: bool = False
    kinematic: bool = False
    dynamic: bool = False
    mode: str = "cached"
    scale: float = 1.0
    shapes: list = field(default_factory=list)
    # cached grid (body frame)
    origin: np.ndarray | None = None
    cell: float = 0.0
    dist: np.ndarray | None = None
    sdist: np.ndarray | None = None
    normal: np.ndarray | None = None
    flags: np.ndarray | None = None  # uint8 per cell: what the lookup needs (walls.cell_flags)
    band: float = 0.0
    # pose and velocity
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rot: np.ndarray = field(default_factory=lambda: np.eye(3))
    quat: tuple = (0.0, 0.0, 0.0, 1.0)
    lin_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ang_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    aabb_local: tuple | None = None
    read_t: float = 0.0  # simulated time of the last pose read (kinematic velocity)

    @property
    def volume_mapped(self) -> bool:
        """Made of primitives and cached: the grid's ``sdist`` is the ghost-lattice SPH distance
        itself (``walls.sph_distance``, interpolated tricubic), not ``d`` plus a correction."""
        return self.mode == "cached" and all(
            s.kind in ("box", "sphere", "cylinder", "capsule") for s in self.shapes)

    def read_pose(self, dt: float | None = None, velocity_from_engine: bool = False):
        pos, q = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        pos = np.array(pos, dtype=np.float64)
        rot = quat_to_matrix(q)
        if velocity_from_engine:
            lv, av = pb.getBaseVelocity(self.body, physicsClientId=self.client)
            self.lin_vel, self.ang_vel = np.array(lv, float), np.array(av, float)
        elif dt:
            self.lin_vel = (pos - self.pos) / dt
            dr = rot @ self.rot.T  # small rotation over dt -> angular velocity
            w = np.array([dr[2, 1] - dr[1, 2], dr[0, 2] - dr[2, 0], dr[1, 0] - dr[0, 1]]) / 2.0
            self.ang_vel = w / dt
        self.pos, self.rot, self.quat = pos, rot, q

    def world_aabb(self, margin: float):
        lo, hi = pb.getAABB(self.body, -1, physicsClientId=self.client)
        lo = np.array(lo) - margin
        hi = np.array(hi) + margin
        n = pb.getNumJoints(self.body, physicsClientId=self.client)
        for link in range(n):
            a, b = pb.getAABB(self.body, link, physicsClientId=self.client)
            lo = np.minimum(lo, np.array(a) - margin)
            hi = np.maximum(hi, np.array(b) + margin)
        return lo, hi


class ColliderSet:
    """The colliders of a scene, and the queries that fill ``WallData``.

    client     PyBullet client id (used as given; never connected, reset or stepped here)
    radius     particle radius r (contact distance)
    support    kernel support h (walls act on density and pressure within h)
    resolution grid cell of the cached mode, m (default: the particle radius, half the
               spacing; a concave edge's distance is off by up to a quarter cell)
    kernel     density kernel of the fluid ("cubic", "wendland", "poly6"): the volume maps of
               edges and corners (``walls.sph_distance``) integrate it
    contact    contact distance from volume-mapped colliders, m (default: the radius;
               ``contact_distance``)
    """

    def __init__(self, client: int, radius: float, support: float, resolution: float | None = None,
                 kernel: str = "cubic", contact: float | None = None):
        self.client = client
        self.radius = float(radius)
        self.contact = float(contact or radius)  # contact distance of volume-mapped colliders
        self.support = float(support)
        self.resolution = float(resolution or radius)
        self.kernel = kernel
        self.colliders: list[Collider] = []
        self.queries = 0  # getClosestPoints calls made, all modes
        self.candidates = 0  # particles that passed the broad phase, last query
        self._sphere = None
        self._probe = None
        self._mask = None
        self._cand = np.zeros(1, np.int64)
        self._bounds = np.zeros(6)  # the particles' bounding box of the last query
        self.grid_workers = grid_workers()  # processes that build a grid (FORKED_NODES)

    def __len__(self):
        return len(self.colliders)

    # -- loading ------------------------------------------------------------------------
    def load(self, urdf: str, name: str | None = None, position=(0, 0, 0),
             orientation=(0, 0, 0, 1), scale: float = 1.0, restitution: float = 0.0,
             friction: float = 0.0, penetration_only: bool = False, kinematic: bool = False,
             mode: str = "cached", where: str = "collider") -> Collider:
        """Load a static (or kinematic) collider from a URDF with ``useFixedBase``."""
        check_urdf(urdf, where)
        if len(orientation) == 3:
            orientation = pb.getQuaternionFromEuler(orientation)
        body = pb.loadURDF(urdf, list(position), list(orientation), useFixedBase=True,
                           globalScaling=scale, flags=pb.URDF_USE_IMPLICIT_CYLINDER,
                           physicsClientId=self.client)
        if body < 0:
            raise ConfigError(f"{where}: PyBullet could not load {urdf}")
        return self.add_body(body, urdf, name, scale, restitution, friction, penetration_only,
                             kinematic, mode)

    def add_body(self, body: int, urdf: str = "", name: str | None = None, scale: float = 1.0,
                 restitution: float = 0.0, friction: float = 0.0,
                 penetration_only: bool = False, kinematic: bool = False,
                 mode: str = "cached", dynamic: bool = False) -> Collider:
        """Use a body already in the client (e.g. the user's own) as a collider."""
        if mode not in ("cached", "direct"):
            raise ConfigError(f"collider.mode: must be 'cached' or 'direct', got {mode!r}")
        name = name or os.path.splitext(os.path.basename(urdf))[0] or f"body{body}"
        names = {c.name for c in self.colliders}
        base, k = name, 1
        while name in names:
            k += 1
            name = f"{base}_{k}"
        c = Collider(name=name, body=body, client=self.client, urdf=urdf,
                     restitution=restitution, friction=friction,
                     penetration_only=penetration_only, kinematic=kinematic, dynamic=dynamic,
                     mode=mode, scale=scale)
        c.read_pose()
        c.shapes = self._shapes(body, urdf)
        if mode == "cached":
            self._build_grid(c)
        self.colliders.append(c)
        return c

    def _shapes(self, body: int, urdf: str) -> list[Shape]:
        out = []
        for link in range(-1, pb.getNumJoints(body, physicsClientId=self.client)):
            for sd in pb.getCollisionShapeData(body, link, physicsClientId=self.client):
                geom, dims, fn = sd[2], sd[3], sd[4]
                fn = fn.decode() if isinstance(fn, bytes) else fn
                kind = {pb.GEOM_BOX: "box", pb.GEOM_SPHERE: "sphere",
                        pb.GEOM_CYLINDER: "cylinder", pb.GEOM_CAPSULE: "capsule",
                        pb.GEOM_MESH: "mesh"}.get(geom, "other")
                out.append(Shape(kind, tuple(dims), fn or None, tuple(sd[5]), tuple(sd[6]), link))
        return out

    # -- closest points -----------------------------------------------------------------
    def _closest(self, c: Collider, point, radius: float, threshold: float):
        """(d, n) from the centre of a sphere of ``radius`` at ``point`` to body ``c``; the
        smallest distance over its links and shapes, or None beyond ``threshold``."""
        if self._sphere is None:
            self._sphere = pb.createCollisionShape(pb.GEOM_SPHERE, radius=self.radius,
                                                   physicsClientId=self.client)
            self._probe = pb.createCollisionShape(pb.GEOM_SPHERE, radius=1e-3,
                                                  physicsClientId=self.client)
        shape = self._sphere if radius == self.radius else self._probe
        self.queries += 1
        pts = pb.getClosestPoints(bodyA=-1, bodyB=c.body, distance=threshold,
                                  collisionShapeA=shape, collisionShapePositionA=list(point),
                                  physicsClientId=self.client)
        if not pts:
            return None
        best = min(pts, key=lambda q: q[8])
        return best[8] + radius, best[7]

    def _closest_into(self, c: Collider, points, radius: float, threshold: float, out):
        """``_closest`` at each row of ``points`` (world frame) into ``out`` (n, 4): the distance
        and the normal; rows beyond ``threshold`` are left as they are."""
        for k, p in enumerate(points.tolist()):
            r = self._closest(c, p, radius, threshold)
            if r is not None:
                out[k, 0] = r[0]
                out[k, 1:] = r[1]

    def _closest_nodes(self, c: Collider, points, radius: float, threshold: float,
                       default: float) -> np.ndarray:
        """(n, 4) distance and normal of ``_closest`` at ``points`` (world frame), ``default``
        and a zero normal beyond ``threshold``; split among forked processes where it pays
        (FORKED_NODES). A process that fails has its share asked again here, so the answer
        is the same as from one process (tested)."""
        n = len(points)
        workers = self.grid_workers if n >= FORK_MIN_NODES and self._forkable() else 1
        if workers <= 1:
            out = np.empty((n, 4))
            self._fill_rows(c, points, radius, threshold, default, out, 0, n)
            return out
        cuts = np.linspace(0, n, workers + 1).astype(np.int64)
        buf = mmap.mmap(-1, n * 4 * 8)  # anonymous and shared with the children
        out = np.frombuffer(buf, np.float64).reshape(n, 4)  # each share fills its own rows
        children = {}
        try:
            for w in range(1, workers):
                a, b = int(cuts[w]), int(cuts[w + 1])
                with warnings.catch_warnings():
                    # Python >= 3.12 warns of fork in a threaded process (Numba's pool); the
                    # child runs no thread, only PyBullet and NumPy, and leaves by os._exit
                    warnings.simplefilter("ignore", DeprecationWarning)
                    pid = os.fork()
                if pid == 0:  # pragma: no cover (the child's coverage is not collected)
                    code = 1
                    try:
                        self._fill_rows(c, points, radius, threshold, default, out, a, b)
                        code = 0
                    finally:
                        os._exit(code)
                children[pid] = (a, b)
            start = time.perf_counter()
            self._fill_rows(c, points, radius, threshold, default, out, 0, int(cuts[1]))
            # a share as large as this process's takes as long; one that takes far longer (a
            # child stuck on a lock it inherited) is stopped and asked again here
            deadline = time.perf_counter() + 5.0 * (time.perf_counter() - start) + FORK_GRACE
            while children:
                for pid in list(children):
                    done, status = os.waitpid(pid, os.WNOHANG)
                    if done:
                        a, b = children.pop(pid)
                        if os.waitstatus_to_exitcode(status) == 0:
                            self.queries += b - a
                        else:  # ask its share again here
                            self._fill_rows(c, points, radius, threshold, default, out, a, b)
                if children and time.perf_counter() > deadline:
                    for pid in list(children):
                        _stop(pid)
                        self._fill_rows(c, points, radius, threshold, default, out,
                                        *children.pop(pid))
                elif children:
                    time.sleep(0.005)
            return np.array(out)
        finally:
            for pid in children:  # interrupted: stop the others
                _stop(pid)
            del out
            buf.close()

    def _fill_rows(self, c: Collider, points, radius, threshold, default, out, a: int, b: int):
        """Rows ``[a, b)`` of ``_closest_nodes``' answer: ``default`` and a zero normal, then
        ``_closest`` where the surface is within ``threshold`` (a share, or a share asked
        again after its process failed)."""
        out[a:b, 0] = default
        out[a:b, 1:] = 0.0
        self._closest_into(c, points[a:b], radius, threshold, out[a:b])

    def _forkable(self) -> bool:
        """Whether grid queries may run in forked processes: Linux (fork is the platform's
        own), and a DIRECT client, whose world lives in this process (a GUI or shared-memory
        client's does not)."""
        if not sys.platform.startswith("linux"):
            return False
        try:
            info = pb.getConnectionInfo(physicsClientId=self.client)
        except pb.error:
            return False
        return bool(info.get("isConnected")) and info.get("connectionMethod") == pb.DIRECT

    def _cache_key(self, c: Collider) -> str:
        h = hashlib.sha256()
        if c.urdf and os.path.isfile(c.urdf):
            with open(c.urdf, "rb") as f:
                h.update(f.read())
            for s in c.shapes:
                if s.mesh and os.path.isfile(s.mesh):
                    with open(s.mesh, "rb") as f:
                        h.update(f.read())
        else:
            h.update(repr([(s.kind, s.dims, s.position, s.orientation) for s in c.shapes]).encode())
        h.update(repr((c.scale, round(self.resolution, 9), round(self.support, 9), self.kernel,
                       round(2.0 * self.radius, 9), GRID_VERSION)).encode())
        return h.hexdigest()[:24]

    def _build_grid(self, c: Collider):
        """Sample distance and normal on a grid around the collider, in its body frame."""
        band = self.support + 2.0 * self.resolution
        lo, hi = c.world_aabb(band)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        local = (corners - c.pos) @ c.rot
        llo, lhi = local.min(axis=0), local.max(axis=0)
        # the grid must resolve the thinnest part (a wall thinner than two cells would lose its
        # inside and let particles through): at most half the smallest primitive dimension
        # (PyBullet reports the primitives' dimensions already scaled by globalScaling)
        feats = [min(sh.dims[:3]) for sh in c.shapes if sh.kind == "box"]
        feats += [2 * sh.dims[0] for sh in c.shapes if sh.kind == "sphere"]
        feats += [2 * sh.dims[1] for sh in c.shapes if sh.kind in ("cylinder", "capsule")]
        cell = min([self.resolution] + [0.5 * f for f in feats if f > 0])
        dims = np.maximum(np.ceil((lhi - llo) / cell).astype(int) + 1, 2)
        if int(np.prod(dims)) > 8_000_000:
            cell = float(((lhi - llo).prod() / 8_000_000) ** (1 / 3))
            dims = np.maximum(np.ceil((lhi - llo) / cell).astype(int) + 1, 2)
        c.origin, c.cell, c.band = llo.astype(np.float64), float(cell), float(band)
        c.aabb_local = (llo, lhi)
        key = self._cache_key(c)
        path = os.path.join(CACHE_DIR, f"{key}.npz")
        if os.path.isfile(path) and self._load_grid(c, path, dims):
            return
        dist, normal = self._sample_grid(c, llo, cell, dims, band)
        c.dist, c.normal = dist, normal
        c.sdist = self._sph_distance(c, dist, normal)
        self._ready(c)
        self._save_grid(c, path)

    @staticmethod
    def _save_grid(c: Collider, path: str):
        """Cache the grid as the lookup reads it (``_ready``'s float32 nodes, x fastest, and
        the cell flags, computed from the float64 grid), so that a later run loads it without
        converting: ``Simulation.from_scene`` of the peer dam break (its tank's grid holds 8M
        nodes) took 3.8 -> 1.3 s (2026-12-17), the float64 grid's decompression, cell flags and
        conversions gone. The answers are the same bits (tested)."""
        try:
            os.makedirs(CACHE_DIR, exist_ok=True)
            tmp = path + f".{os.getpid()}.tmp.npz"
            np.savez_compressed(tmp, **{k: getattr(c, k).transpose(_x_axes(getattr(c, k)))
                                        for k in GRID_FIELDS})
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only cache only costs the rebuild next time

    @staticmethod
    def _load_grid(c: Collider, path: str, dims) -> bool:
        """A cached grid of these dimensions into ``c`` (x fastest, views of the file's
        C-ordered arrays); False for an entry that does not fit or cannot be read."""
        try:
            with np.load(path) as z:
                grid = {k: z[k] for k in GRID_FIELDS}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return False  # a corrupt entry: rebuilt and written again
        grid = {k: a.transpose(_x_axes(a)) for k, a in grid.items()}
        shape = tuple(int(d) for d in dims)
        if (any(a.shape[:3] != shape or a.dtype != (np.uint8 if k == "flags" else np.float32)
                for k, a in grid.items()) or grid["normal"].shape[3:] != (3,)):
            return False
        for k, a in grid.items():
            setattr(c, k, a)
        return True

    def _ready(self, c: Collider):
        """The grid as the lookup reads it: float32 node arrays (half the memory traffic of a
        lookup that runs after the fluid's passes have evicted the grid from cache: peer tank
        330 -> 165 MB; the distances stay within 1e-7 relative) and the cell flags."""
        band = min(c.band, self.support)
        # a cell whose corners all read this much lies beyond the band everywhere; the grid's
        # clamp (c.band) must reach it, else no cell is far
        far = band + 0.5 * math.sqrt(3.0) * c.cell
        far = far if far <= c.band * (1.0 - 1e-6) else FAR
        c.flags = np.empty(c.dist.shape, np.uint8)
        # the general lookup's answer beyond the band (margin: it reads float32 nodes)
        beyond = band + 1e-5 * c.cell
        cell_flags(c.dist, c.sdist, c.normal, c.cell, band + c.cell, far, beyond, c.flags)
        c.dist = x_fastest(c.dist, np.float32)
        c.sdist = x_fastest(c.sdist, np.float32)
        c.normal = x_fastest(c.normal, np.float32)
        c.flags = x_fastest(c.flags)

    def _sample_grid(self, c: Collider, llo, cell: float, dims, band: float):
        """``getClosestPoints`` at the grid nodes (body frame). Coarse to fine: a pass at 4x the
        cell first; a fine node is queried only where the coarse distance says the surface may
        be within ``band`` (the rest keep the coarse value, whose sign is what matters)."""
        dims = np.asarray(dims)

        def query(points):
            # once per grid node, then cached on disk; the frames' rotations in bulk: 22.4 ->
            # 12.6 us a node (the dam break's tank, medians of 5 alternations), the same answers
            out = self._closest_nodes(c, c.pos + points @ c.rot.T, 1e-3, band + 8.0 * cell,
                                      band)
            return out[:, 0], out[:, 1:] @ c.rot

        axes = [llo[k] + cell * np.arange(dims[k]) for k in range(3)]
        cdims = (dims - 1) // 4 + 2
        caxes = [llo[k] + 4 * cell * np.arange(cdims[k]) for k in range(3)]
        cp = np.stack(np.meshgrid(*caxes, indexing="ij"), axis=-1).reshape(-1, 3)
        cd, _ = query(cp)
        cd = cd.reshape(tuple(cdims))
        # coarse distance at every fine node (trilinear), and the nodes near the surface
        fine = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        approx = _trilinear_grid(cd, (fine - llo) / (4 * cell))
        near = np.abs(approx) < band + 4.0 * cell * math.sqrt(3.0)
        dist = np.minimum(approx, band)
        normal = np.zeros((len(fine), 3))
        d_near, n_near = query(fine[near])
        self._sign_behind_mesh(c, fine[near], d_near, n_near, cell)
        dist[near] = np.minimum(d_near, band)
        normal[near] = n_near
        return dist.reshape(tuple(dims)), normal.reshape(tuple(dims) + (3,))

    def _sign_behind_mesh(self, c: Collider, points, d, nrm, cell: float):
        """Grid nodes behind an oriented mesh get a negative distance and the normal that
        points back to the front, in place.

        PyBullet's concave meshes are two-sided: the distance is unsigned and the normal points
        away from the nearest face on either side, so a particle that got past a zero-thickness
        face (a pool's riser) was held on the wrong side and kept leaking. The mesh file's
        winding says which side is open (the pool's faces point into the basin): behind every
        nearby face is solid, as inside a box is. Done only when the triangles read from the
        file agree with PyBullet's distances (median within a tenth of a cell)."""
        tris = self._mesh_triangles(c)
        if tris is None or len(points) == 0:
            return
        e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
        fn = np.cross(e1, e2)
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-30)
        ours = np.empty(len(points))
        front = np.zeros(len(points), np.int64)
        pseudo = np.empty((len(points), 3))
        tol = 1e-6 + 1e-3 * cell
        mesh_sides(np.ascontiguousarray(points), tris, fn, tol, ours, front, pseudo)
        close = d < 0.5 * self.support
        if not close.any() or np.median(np.abs(ours[close] - d[close])) > 0.1 * cell:
            return
        behind = (front == 0) & (ours > 1e-9)
        d[behind] = -ours[behind]
        nrm[behind] = -nrm[behind]
        # a node on the surface: PyBullet's normal may point either way (measured: down on the
        # pool's step floor, which bent the interpolated distance below it positive)
        on = ours <= tol
        nrm[on] = pseudo[on]

    def _mesh_triangles(self, c: Collider):
        """The triangles (T, 3, 3) of a static collider made only of OBJ meshes, in its body
        frame (mesh scale and shape pose applied); None for anything else."""
        if c.dynamic or c.kinematic or not c.shapes or any(
                s.kind != "mesh" or not s.mesh or not s.mesh.lower().endswith(".obj")
                or not os.path.isfile(s.mesh) or s.link != -1 for s in c.shapes):
            return None
        out = []
        for s in c.shapes:
            verts, faces = [], []
            with open(s.mesh) as f:
                for line in f:
                    parts = line.split()
                    if not parts:
                        continue
                    if parts[0] == "v":
                        verts.append([float(v) for v in parts[1:4]])
                    elif parts[0] == "f":
                        idx = [int(q.split("/")[0]) for q in parts[1:]]
                        idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                        faces += [(idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1)]
            if not faces:
                return None
            v = np.asarray(verts, float) * np.asarray(s.dims[:3], float)
            rot = np.asarray(pb.getMatrixFromQuaternion(s.orientation)).reshape(3, 3)
            v = v @ rot.T + np.asarray(s.position, float)
            out.append(v[np.asarray(faces)])
        return np.ascontiguousarray(np.concatenate(out))

    def _sph_distance(self, c: Collider, dist: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Equivalent-plane distances for the SPH wall terms (``walls.sph_distance``); a mesh
        has no volume map (no closed inside to integrate over), so it keeps the nearest-face
        distance (signed behind an oriented mesh, ``_sign_behind_mesh``)."""
        if not c.volume_mapped:
            return dist.copy()
        return sph_distance(dist, normal, c.cell, self.support, 2.0 * self.radius, self.kernel)

    def contact_distance(self, c: Collider) -> float:
        """Contacts hold particle centres this far from collider ``c``: ``contact`` where the
        walls' SPH terms see edges and corners (volume-mapped primitives), the particle radius
        elsewhere (meshes and direct mode see the nearest face only; at 0.5 r the pool scene's
        stepped mesh leaked 111 particles in 1.5 s against 11 at r)."""
        return self.contact if c.volume_mapped else self.radius

    # -- per step -------------------------------------------------------------------------
    def update_poses(self, t: float):
        """Read the poses of moving colliders at simulated time ``t``. A kinematic collider's
        velocity is its pose change over the time since the previous read (the user sets the
        pose for the time the next step starts at, as ``Simulation`` does for scripted motion)."""
        for c in self.colliders:
            if c.kinematic:
                elapsed = t - c.read_t
                if elapsed > 0.0:
                    c.read_pose(elapsed)
                    c.read_t = t
            elif c.dynamic:
                c.read_pose(velocity_from_engine=True)

    def query(self, x: np.ndarray, walls: WallData):
        """Fill ``walls`` (d, ds, n, g, v for every particle) at positions ``x``: one row per
        collider with a particle in its widened AABB, in collider order (``walls.row``); a
        collider whose AABB misses the particles' bounding box is not looked up at all."""
        margin = self.support
        total = 0
        rows = 0
        if x.shape[0]:
            particle_bounds(x, self._bounds)
        boxes = []
        for c in self.colliders:
            lo, hi = c.world_aabb(margin) if (c.kinematic or c.dynamic or not hasattr(c, "_aabb")) \
                else c._aabb
            if not (c.kinematic or c.dynamic):
                c._aabb = (lo, hi)
            near = bool(x.shape[0]) and not (np.any(lo > self._bounds[3:])
                                              or np.any(hi < self._bounds[:3]))
            boxes.append((lo, hi, near))
        walls.reserve(sum(b[2] for b in boxes), x.shape[0])
        for ci, (c, (lo, hi, near)) in enumerate(zip(self.colliders, boxes)):
            walls.row[ci] = -1
            if not near:
                continue  # no particle near: no row (every answer FAR)
            d, ds, n, g, v = walls.storage(rows)
            if c.mode == "cached":
                # dynamic chunks: the particles near a wall (a tank's floor) are a run of the
                # cell order, and static halves left one thread all the work (peer dam break
                # at 125k particles: 8.7 -> 3.0 ms)
                with numba.parallel_chunksize(LOOKUP_CHUNK):
                    lookup_grid(x, c.pos, c.rot, c.lin_vel, c.ang_vel, lo, hi, c.origin, c.cell,
                                c.dist, c.sdist, c.normal, c.flags, min(c.band, self.support),
                                c.volume_mapped, self.contact_distance(c), d, ds, n, g, v,
                                self._cand)
                near = int(self._cand[0])
            else:
                near = self._query_direct(c, x, d, ds, n, g, v, lo, hi)
            total += near
            if near:
                walls.row[ci] = rows
                rows += 1
        walls.rows = rows
        self.candidates = total

    def _query_direct(self, c: Collider, x, out_d, out_ds, out_n, out_g, out_v, lo, hi) -> int:
        """Exact reference: one ``getClosestPoints`` per candidate particle, into one row of
        the wall data."""
        if self._mask is None or self._mask.shape[0] != x.shape[0]:
            self._mask = np.zeros(x.shape[0], np.bool_)
        n = broad_phase(x, lo, hi, self._mask)
        out_d.fill(FAR)
        out_ds.fill(FAR)
        idx = np.flatnonzero(self._mask)
        for i in idx:  # PyBullet has no batched closest-point call; this is the reference mode
            r = self._closest(c, x[i], self.radius, self.support)
            if r is None:
                continue
            d, nrm = r
            nrm = np.asarray(nrm)
            out_d[i] = d
            out_ds[i] = d
            out_n[i] = nrm
            out_g[i] = nrm
            s = x[i] - d * nrm - c.pos
            out_v[i] = c.lin_vel + np.cross(c.ang_vel, s)
        return n
