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
