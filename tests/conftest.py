import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


@pytest.fixture(autouse=True)
def _from_the_project_root(monkeypatch):
    """Every test runs in the project's root, whatever folder pytest was started in: the tests
    name its files as the README's commands do (``urdf/pool.urdf``, ``scenes/box.toml``)."""
    monkeypatch.chdir(ROOT)


def assert_same_states(a, b, x_tol, v_rel, p_rel, v_min=1e-3):
    """Two runs' ``FluidState``s agree particle by particle (matched by id): positions to
    ``x_tol`` m, velocities to ``v_rel`` of the fastest (which must exceed ``v_min``, so the
    run moved), pressures to ``p_rel`` of the largest."""
    import numpy as np
    oa, ob = a.order_by_id(), b.order_by_id()
    vs = np.abs(a.v).max()
    assert vs > v_min
    assert np.abs(a.x[oa] - b.x[ob]).max() < x_tol
    assert np.abs(a.v[oa] - b.v[ob]).max() < v_rel * vs
    assert np.abs(a.p[oa] - b.p[ob]).max() < p_rel * np.abs(a.p).max()


def held_box_force(params):
    """A 0.2 m box held half submerged in water 0.2 m deep in a 0.44 m tank (``params`` at
    0.02 m spacing), gravity ramped in over 0.4 s: (the fluid's vertical force on it averaged
    over 0.6-1.2 s, rho0 g V_submerged at its draft in the settled water), N."""
    import numpy as np
    from sph_bullet.simulation import Simulation
    from sph_bullet.tools.sweep import draft
    urdf = os.path.join(ROOT, "urdf")
    L, a = 0.44, 0.2
    sim = Simulation(params, [((0, 0, 0), (L, L, 0.2))], domain=((-0.1,) * 3, (L + 0.1,) * 3))
    sim.settle = 0.4
    sim.add_collider(os.path.join(urdf, "box_tank.urdf"), scale=L)
    body = sim.add_body(os.path.join(urdf, "cube.urdf"), position=(L / 2, L / 2, 0.2),
                        scale=2.0, density=500.0, hold=1e9)
    fz = []
    while sim.state.t < 1.2:
        sim.step()
        if sim.state.t > 0.6:
            fz.append(sim.body_force[1][2])
    d = draft({"edge": a, "area": L * L, "floor": 0.0}, sim.state.n * params.spacing ** 3,
              float(body.pos[2]) - a / 2)
    sim.close()
    return float(np.mean(fz)), params.rest_density * 9.81 * a * a * d * a
