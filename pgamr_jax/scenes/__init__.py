"""Scenes: initial states, boundary conditions and exact solutions, one file per family.

Each file also declares the scene's config schema; `registry.SCENES` discovers them, so a new scene is one new
file here (the names below are re-exported for the Python API).
"""

from .base import AbstractScene
from .noh import Noh
from .registry import SCENES
from .riemann import Riemann
from .riemann2d import Riemann2D
from .sedov import Sedov
from .shu_osher import ShuOsher
from .smooth import EntropyWave, IsentropicVortex

__all__ = [
    "SCENES",
    "AbstractScene",
    "Noh",
    "EntropyWave",
    "IsentropicVortex",
    "Riemann",
    "Riemann2D",
    "Sedov",
    "ShuOsher",
]
