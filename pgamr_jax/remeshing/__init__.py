"""Remeshing: kernels, the plain kernel remesh, the positive limiter, the particle repair, the volume defect.

One file per member: `kernels` (the 1D kernels, each with its radius), `plain` (the gather-stencil remesh and
interpolation, and the remesher interface), `positive` (the flux-corrected positive remesher, generic over its
sharp kernel and its positive base), `repair` (the conservative repair of particles before a positive remesh),
`volume_defect` (the correction of the remeshed volume on grids whose cell volumes vary). The config edge names
a kernel (`numerics.kernel`) and a limiter (`numerics.limiter`) separately; `registry` owns both sets of names
and turns a pair into a remesher.
"""

from . import volume_defect
from .kernels import AbstractKernel, CubicBSpline, LinearHat, MPrime4
from .plain import AbstractRemesher, KernelRemesher, computed_apart, interpolate, remesh, symmetric_sum
from .positive import EXCHANGE, PositiveRemesher, admissible_fraction
from .registry import KERNELS, LEGACY_KERNELS, LIMITERS, make_remesher

__all__ = [
    "EXCHANGE",
    "KERNELS",
    "LEGACY_KERNELS",
    "LIMITERS",
    "AbstractKernel",
    "AbstractRemesher",
    "CubicBSpline",
    "KernelRemesher",
    "LinearHat",
    "MPrime4",
    "PositiveRemesher",
    "admissible_fraction",
    "computed_apart",
    "interpolate",
    "make_remesher",
    "remesh",
    "symmetric_sum",
    "volume_defect",
]
