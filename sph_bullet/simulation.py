"""A fluid in a PyBullet world: colliders, two-way coupled bodies, and the step recipe.

``Simulation.step()``:

1. colliders: read kinematic and dynamic poses; query distances, normals, velocities (walls);
2. contacts: move particles out of colliders and reflect their velocity (restitution);
3. step size: the fluid's neighbours, then the CFL bound over them (``FluidSolver.plan``:
   spray that touches nothing does not hold the step);
4. fluid: density, pressure, forces, integration (``FluidSolver.step``);
5. coupling: the fluid's pressure and contact impulses on each dynamic body go to PyBullet
   (``applyExternalForce``/``applyExternalTorque``, world frame) and PyBullet steps them;
6. guard: escapes from the domain are counted; a non-finite value stops the run.

Build one from a scene file (``Simulation.from_scene``) or in Python around your own PyBullet
client (``Simulation(params, blocks, client=cid)``), then ``step()`` in your own loop.
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from .colliders import ColliderSet
from .config import BodyConfig, ColliderConfig, SceneConfig, load_scene
from .contacts import contact_wrench, resolve_contacts
from .forces import wall_reaction
from .integrate import scan_state
from .params import ConfigError, FluidParams
from .solver import FluidSolver
from .state import FluidState, sample_block
from .timers import PhaseTimer
from .walls import WallData


def gravity_ramp(t: float, duration: float) -> float:
    """Fraction of gravity at time ``t`` of a ramp over ``duration``:
    0.5 (sin((t/T - 0.5) pi) + 1) (Adami, Hu & Adams 2012, sec. 6; PySPH's hydrostatic_tank)."""
    return 0.5 * (math.sin((min(t / duration, 1.0) - 0.5) * math.pi) + 1.0)


class SimulationError(RuntimeError):
    """A failure during the run (non-finite state, runaway speed, overflow)."""


def shape_volume(shape) -> float:
    k, d = shape.kind, shape.dims
    if k == "box":
        return float(d[0] * d[1] * d[2])
    if k == "sphere":
        return 4.0 / 3.0 * math.pi * d[0] ** 3
    if k == "cylinder":
        return math.pi * d[1] ** 2 * d[0]
    if k == "capsule":
        return math.pi * d[1] ** 2 * d[0] + 4.0 / 3.0 * math.pi * d[1] ** 3
    raise ConfigError(f"cannot compute the volume of a {k} shape; use box, sphere or cylinder "
                      f"collision shapes for bodies")


class Simulation:
    """Fluid + PyBullet colliders + dynamic bodies.

    params     FluidParams
    blocks     list of (min, max[, velocity]) boxes of fluid
    client     a PyBullet client id to attach to (None: connect DIRECT and own it)
    gravity    (3,) m/s^2; applied to PyBullet only when the simulation owns the client
    domain     (min, max): a particle outside counts as escaped
    """

    def __init__(self, params: FluidParams, blocks, client: int | None = None,
                 gravity=(0.0, 0.0, -9.81), domain=None, collider_resolution: float = 0.0,
                 name: str = "fluid", packing: float = 1.0):
        """``packing`` < 1 samples the blocks closer than the rest spacing (stress tests: an
        over-packed start), with the particle mass of the rest spacing."""
        self.params = params
        self.name = name
        self.owns_client = client is None
        self.client = pb.connect(pb.DIRECT) if client is None else client
        if self.owns_client:
            pb.setGravity(*gravity, physicsClientId=self.client)
        self.gravity = np.asarray(gravity, dtype=np.float64)
        xs, vs = [], []
        for b in blocks:
            lo, hi = b[0], b[1]
            vel = b[2] if len(b) > 2 else (0.0, 0.0, 0.0)
            x = sample_block(lo, hi, params.spacing * packing)
            xs.append(x)
            vs.append(np.broadcast_to(np.asarray(vel, float), x.shape))
        x = np.concatenate(xs) if xs else np.zeros((0, 3))
        v = np.concatenate(vs) if vs else np.zeros((0, 3))
        # m = rho0 V_fluid / n (report sec. 3.1); each lattice particle fills spacing^3
        mass = params.rest_density * params.spacing ** 3
        self.state = FluidState.from_positions(x, mass, params.rest_density, v=v)
        self.n0 = self.state.n
        self.mass0 = mass * self.n0
        self.timer = PhaseTimer()
        # contacts hold particle centres fluid.contact_distance radii from volume-mapped walls
        # (ColliderSet.contact_distance)
        self.colliders = ColliderSet(self.client, params.radius, params.h,
                                     collider_resolution or None, params.kernel,
                                     params.contact_distance * params.radius)
        self.walls = WallData(0, self.state.n)
        self.fluid = FluidSolver(params, self.state, gravity, self.walls, self.timer)
        lo = np.asarray(domain[0] if domain else (-np.inf,) * 3, float)
        hi = np.asarray(domain[1] if domain else (np.inf,) * 3, float)
        self.domain = (lo, hi)
        self.escaped = 0
        self.motions: dict[int, tuple] = {}
        self.bodies: list = []  # (collider index, mass)
        self.wrench = np.zeros((0, 6))  # (C, 6) force (N) and torque (N m) of the fluid
        self._contact = np.zeros((0, 6))  # per collider, last step: the contact part of it
        self.impulse_total = np.zeros((0, 3))  # (C, 3) impulse the fluid gave each, N s
        self.measure_wall_forces = False  # static colliders too (diagnostics, tests)
        self.settle = 0.0  # s: the fluid's gravity ramps in over this time (bodies: use hold)
        self.hold: dict[int, tuple] = {}  # collider index -> (release time, position, quat)
        self._impulse = np.zeros_like(self.state.x)
        self.contacts = 0
        self.max_density_error = 0.0
        # runaway guard: far above anything the EOS or a fall in the domain can produce
        span = float(np.max(hi - lo)) if np.all(np.isfinite(hi - lo)) else 100.0
        self.max_speed = 10.0 * max(params.sound, math.sqrt(2 * 9.81 * span), 10.0)

    # -- building -------------------------------------------------------------------------
    @classmethod
    def from_scene(cls, scene: SceneConfig | str, client: int | None = None) -> "Simulation":
        if isinstance(scene, str):
            scene = load_scene(scene)
        sim = cls(scene.fluid, [(b.min, b.max, b.velocity) for b in scene.blocks], client,
                  scene.gravity, (scene.domain_min, scene.domain_max),
                  scene.collider_resolution, scene.name)
        sim.scene = scene
        sim.settle = scene.settle
        from .checkpoint import scene_digest
        sim.scene_digest = scene_digest(scene.path) if getattr(scene, "path", "") else ""
        for k, c in enumerate(scene.colliders):
            sim.add_collider_config(c, f"collider[{k}]")
        for k, b in enumerate(scene.bodies):
            sim.add_body_config(b, f"body[{k}]")
        return sim

    def _resize_walls(self):
        self.walls.resize(len(self.colliders), self.state.n)
        nc = len(self.colliders)
        for name, cols in (("wrench", 6), ("_contact", 6), ("impulse_total", 3)):
            old = getattr(self, name)
            new = np.zeros((nc, cols))
            new[:len(old)] = old[:nc]
            setattr(self, name, new)

    def add_collider(self, urdf: str, **kw):
        """Load a static or kinematic collider from a URDF (see ``ColliderSet.load``)."""
        c = self.colliders.load(urdf, **kw)
        self._resize_walls()
        return c

    def add_collider_config(self, c: ColliderConfig, where="collider"):
        col = self.add_collider(c.urdf, name=c.name or None, position=c.position,
                                orientation=c.orientation, scale=c.scale,
                                restitution=c.restitution, friction=c.friction,
                                penetration_only=c.penetration_only, kinematic=c.kinematic,
                                mode=c.mode, where=where)
        if c.motion is not None and c.motion.amplitude > 0:
            self.motions[len(self.colliders) - 1] = (np.array(c.position, float), c.motion,
                                                     col.quat)
        return col

    def add_body_config(self, b: BodyConfig, where="body"):
        return self.add_body(b.urdf, name=b.name or None, position=b.position,
                             orientation=b.orientation, scale=b.scale, density=b.density,
                             velocity=b.velocity, angular_velocity=b.angular_velocity,
                             restitution=b.restitution, friction=b.friction, hold=b.hold,
                             where=where)

    def add_body(self, urdf: str, name=None, position=(0, 0, 0), orientation=(0, 0, 0),
                 scale=1.0, density=500.0, velocity=(0, 0, 0), angular_velocity=(0, 0, 0),
                 restitution=0.0, friction=0.0, hold=0.0, where="body"):
        """A dynamic rigid body, two-way coupled: mass = density x collision volume.

        ``hold`` > 0 keeps it fixed at its initial pose until that simulated time (the water
        settles around it first); the fluid's force on it is still measured meanwhile."""
        from .colliders import check_urdf
        check_urdf(urdf, where)
        if not density > 0:
            raise ConfigError(f"{where}.density: must be positive, got {density}")
        if len(orientation) == 3:
            orientation = pb.getQuaternionFromEuler(orientation)
        body = pb.loadURDF(urdf, list(position), list(orientation), globalScaling=scale,
                           flags=pb.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=self.client)
        col = self.colliders.add_body(body, urdf, name, scale, restitution, friction,
                                      mode="cached", dynamic=True)
        vol = sum(shape_volume(s) for s in col.shapes)
        mass = density * vol
        # inertia of the collision shape at this density (box/sphere/cylinder formulas)
        s = col.shapes[0]
        if s.kind == "box":
            a, b_, c = s.dims
            inertia = [mass / 12 * (b_ * b_ + c * c), mass / 12 * (a * a + c * c),
                       mass / 12 * (a * a + b_ * b_)]
        elif s.kind == "sphere":
            inertia = [0.4 * mass * s.dims[0] ** 2] * 3
        else:
            r, L = s.dims[1], s.dims[0]
            inertia = [mass * (3 * r * r + L * L) / 12] * 2 + [0.5 * mass * r * r]
        pb.changeDynamics(body, -1, mass=mass, localInertiaDiagonal=inertia, linearDamping=0.0,
                          angularDamping=0.0, physicsClientId=self.client)
        pb.resetBaseVelocity(body, list(velocity), list(angular_velocity),
                             physicsClientId=self.client)
        self.bodies.append((len(self.colliders) - 1, mass))
        if hold > 0:
            self.hold[len(self.colliders) - 1] = (float(hold), list(position), list(orientation))
        self._resize_walls()
        self.remove_fluid_inside(len(self.colliders) - 1, 0.5 * self.params.radius)
        return col

    def remove_fluid_inside(self, ci: int | None = None, clearance: float = 0.0) -> int:
        """Drop the particles whose centre lies inside collider ``ci`` (every collider when
        None), or closer than ``clearance`` to its surface, before the first step: a body placed
        in a block of fluid displaces it instead of being shot out by overlapping particles.
        Returns how many were removed; the mass budget (``n0``, ``mass0``) follows."""
        s = self.state
        if s.steps:
            raise ConfigError("remove_fluid_inside: only before the first step")
        if not len(self.colliders) or not s.n:
            return 0
        self.colliders.update_poses(s.t)
        self.colliders.query(s.x, self.walls)
        rows = range(len(self.colliders)) if ci is None else [ci]
        keep = np.ones(s.n, bool)
        for c in rows:
            keep &= self.walls.distance(c) >= clearance
        removed = int(s.n - keep.sum())
        if removed:
            self.state = FluidState.from_positions(s.x[keep], s.mass, self.params.rest_density,
                                                   v=s.v[keep])
            self.n0, self.mass0 = self.state.n, s.mass * self.state.n
            self._impulse = np.zeros_like(self.state.x)
            self.fluid = FluidSolver(self.params, self.state, self.gravity, self.walls,
                                     self.timer)
        self._resize_walls()
        return removed

    # -- stepping -------------------------------------------------------------------------
    def _move_kinematic(self, t: float):
        for ci, (x0, m, q) in self.motions.items():
            c = self.colliders.colliders[ci]
            ax = np.asarray(m.axis, float)
            ax = ax / (np.linalg.norm(ax) or 1.0)
            pos = x0 + m.amplitude * math.sin(2 * math.pi * m.frequency * t) * ax
            pb.resetBasePositionAndOrientation(c.body, pos.tolist(), q,
                                               physicsClientId=self.client)

    def step(self, remaining: float = math.inf) -> float:
        """One step (several substeps when a fixed dt exceeds the stable bound); returns the
        simulated time advanced. The walls and contacts come first, so the step size sees the
        particles where they are (``FluidSolver.plan`` builds the neighbour lists it reads)."""
        self._collide()
        dt, n = self.fluid.plan(remaining)
        for k in range(n):
            if k:
                self._collide()
            self._advance(dt)
        return dt * n

    def _collide(self):
        """Colliders to their poses at the current time, their answers at the particles, and
        the contacts resolved (penetration-only restitution reads the last step's size, the one
        that moved the particles in). The contact impulses wait for the step size in
        ``_contact`` (N s until ``_advance`` divides them)."""
        s, t = self.state, self.timer
        if self.settle > 0.0:
            self.fluid.g[:] = gravity_ramp(s.t, self.settle) * self.gravity
        with t("walls"):
            if self.motions:
                self._move_kinematic(s.t)
            self.colliders.update_poses(s.t)
            if len(self.colliders):
                self.colliders.query(s.x, self.walls)
        if len(self.colliders):
            with t("collisions"):
                self.contacts = 0
                for ci, c in enumerate(self.colliders.colliders):
                    k = int(self.walls.row[ci])
                    if k < 0:  # no particle near it: no contact
                        self._contact[ci] = 0.0
                        continue
                    rc = self.colliders.contact_distance(c)
                    self.contacts += resolve_contacts(
                        s.x, s.v, self.walls.d, self.walls.ds, self.walls.n, self.walls.v, k,
                        rc, c.restitution, c.friction, c.penetration_only, s.dt_prev, s.mass,
                        self._impulse)
                    if c.dynamic or self.measure_wall_forces:
                        contact_wrench(s.x, self._impulse, self.walls.n, k, rc, 1.0, c.pos,
                                       self._contact[ci])

    def _advance(self, dt: float):
        """The fluid's step of ``dt`` after ``_collide``, the bodies' coupling, the guard."""
        couple = bool(self.bodies or self.measure_wall_forces)
        self.fluid.keep_wall_velocities = couple  # the velocities the reaction reads
        self.fluid.step(dt)
        if couple:
            with self.timer("coupling"):
                self._contact /= dt  # impulses (N s) of _collide to forces over this step
                self._couple(dt)
        self._guard()

    def _couple(self, dt: float):
        """The fluid's force and torque on each dynamic body (wall pressure + contact impulses,
        the exact reaction of what the particles received this step), to PyBullet, which then
        steps the bodies. With ``measure_wall_forces`` static colliders are measured too."""
        s, P = self.state, self.params
        seed = P.preset == "seed"
        f = self.fluid
        for ci, c in enumerate(self.colliders.colliders):
            if not (c.dynamic or self.measure_wall_forces):
                continue
            w = self.wrench[ci]
            k = int(self.walls.row[ci])
            if k < 0:  # no particle near it: no wall force
                w[:] = 0.0
            else:
                wall_reaction(s.x, f.v_walls, f.wall_p, s.rho, s.mass, P.h, P.rest_density,
                              seed, self.walls.ds, self.walls.g, self.walls.v, f.phi, f.dphi,
                              f.mnn, f.knn, f.g, P.alpha, P.c0, k, c.pos, w)
            w += self._contact[ci]
            self.impulse_total[ci] += w[:3] * dt
            if c.dynamic:
                pb.applyExternalForce(c.body, -1, w[:3].tolist(), c.pos.tolist(),
                                      pb.WORLD_FRAME, physicsClientId=self.client)
                pb.applyExternalTorque(c.body, -1, w[3:].tolist(), pb.WORLD_FRAME,
                                       physicsClientId=self.client)
        if not self.bodies:
            return
        pb.setTimeStep(dt, physicsClientId=self.client)
        pb.stepSimulation(physicsClientId=self.client)
        for ci, (release, pos, q) in self.hold.items():
            if s.t < release:
                body = self.colliders.colliders[ci].body
                pb.resetBasePositionAndOrientation(body, pos, q, physicsClientId=self.client)
                pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    @property
    def body_force(self) -> dict:
        """{collider index: force (3,) N} of the last step on each dynamic body."""
        return {ci: self.wrench[ci, :3].copy() for ci, _m in self.bodies}

    def _guard(self):
        """Escapes counted; the first non-finite value or runaway speed stops the run with the
        step, the particle and the quantity (the caller saves ``last_good`` and flushes)."""
        s = self.state
        lo, hi = self.domain
        self.escaped, bad, v2 = scan_state(s.x, s.v, s.rho, lo, hi)
        if bad >= 0:
            name = next(k for k, arr in (("position", s.x), ("velocity", s.v), ("density", s.rho))
                        if not np.isfinite(arr[bad]).all())
            raise SimulationError(f"step {s.steps}: particle {int(s.ids[bad])} has a "
                                  f"non-finite {name} at t = {s.t:.4g} s")
        if v2 > self.max_speed ** 2:
            k = int(np.argmax(np.einsum("ij,ij->i", s.v, s.v)))
            raise SimulationError(f"step {s.steps}: particle {int(s.ids[k])} runs away at "
                                  f"{math.sqrt(v2):.3g} m/s (limit {self.max_speed:.3g} "
                                  f"m/s) at t = {s.t:.4g} s")

    # -- checkpoints ----------------------------------------------------------------------
    def rigid_state(self) -> np.ndarray:
        """(C, 13) pose and velocity of every collider: position, quaternion, linear and
        angular velocity (world frame)."""
        out = np.zeros((len(self.colliders), 13))
        for k, c in enumerate(self.colliders.colliders):
            lv, av = c.lin_vel, c.ang_vel
            if c.dynamic:
                lv, av = pb.getBaseVelocity(c.body, physicsClientId=self.client)
            out[k] = np.concatenate([c.pos, c.quat, lv, av])
        return out

    def set_rigid_state(self, rs: np.ndarray):
        """Poses and velocities from ``rigid_state`` (call after restoring ``state.t``)."""
        if rs.shape != (len(self.colliders), 13):
            raise ConfigError(f"--resume: the checkpoint holds {rs.shape[0]} colliders and "
                              f"bodies, the scene {len(self.colliders)}")
        for k, c in enumerate(self.colliders.colliders):
            if not (c.kinematic or c.dynamic):
                continue
            pos, q, lv, av = rs[k, :3], rs[k, 3:7], rs[k, 7:10], rs[k, 10:13]
            pb.resetBasePositionAndOrientation(c.body, pos.tolist(), q.tolist(),
                                               physicsClientId=self.client)
            if c.dynamic:
                pb.resetBaseVelocity(c.body, lv.tolist(), av.tolist(),
                                     physicsClientId=self.client)
            c.read_pose()
            c.lin_vel, c.ang_vel = lv.copy(), av.copy()
            c.read_t = self.state.t

    def run(self, duration: float, callback=None):
        """Advance ``duration`` seconds; ``callback(sim)`` after every step."""
        end = self.state.t + duration
        while self.state.t < end - 1e-12:
            self.step(end - self.state.t)
            if callback:
                callback(self)

    # -- diagnostics ----------------------------------------------------------------------
    def density_error(self):
        return self.fluid.density_error()

    def kinetic_energy(self) -> float:
        return float(0.5 * self.state.mass * np.einsum("ij,ij->", self.state.v, self.state.v))

    def close(self):
        if self.owns_client:
            pb.disconnect(self.client)
