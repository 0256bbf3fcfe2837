"""sph_bullet: SPH water for PyBullet scenes.

The fluid core (``FluidParams``, ``FluidState``, ``FluidSolver``) uses only NumPy and Numba;
PyBullet lives in ``colliders`` and ``bodies``, Rerun in ``recorder``.
"""
import os as _os

from . import numba_cache as _numba_cache

_numba_cache.refresh(_os.path.dirname(_os.path.abspath(__file__)))  # before any kernel loads

from .params import ConfigError, FluidParams  # noqa: E402
from .solver import FluidSolver  # noqa: E402
from .state import FluidState, sample_block  # noqa: E402
from .timers import PhaseTimer  # noqa: E402

__version__ = "0.1.0"
__all__ = ["ConfigError", "FluidParams", "FluidSolver", "FluidState", "PhaseTimer",
           "sample_block", "__version__"]
