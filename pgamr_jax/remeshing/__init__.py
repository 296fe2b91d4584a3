"""Remeshing: kernels, the plain kernel remesh, the positive limiter, the particle repair, the volume defect.

The config edge names a kernel (`numerics.kernel`) and a limiter (`numerics.limiter`) separately; `registry`
owns both sets of names and turns a pair into a remesher.
"""

from .registry import KERNELS, LEGACY_KERNELS, LIMITERS, make_remesher

__all__ = ["KERNELS", "LEGACY_KERNELS", "LIMITERS", "make_remesher"]
