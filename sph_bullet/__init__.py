"""sph_bullet: SPH water for PyBullet scenes.

The fluid core (``FluidParams``, ``FluidState``, ``FluidSolver``) uses only NumPy and Numba;
PyBullet lives in ``colliders`` and ``bodies``, Rerun in ``recorder``.
"""
from .params import ConfigError, FluidParams
from .solver import FluidSolver
from .state import FluidState, sample_block
from .timers import PhaseTimer

__version__ = "0.1.0"
__all__ = ["ConfigError", "FluidParams", "FluidSolver", "FluidState", "PhaseTimer",
           "sample_block", "__version__"]
