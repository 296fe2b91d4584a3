"""The names the config uses for remeshing kernels and limiters, and the remesher a pair of them builds.

A kernel is how particles spread onto the grid (M'4, or the positive cubic B-spline); a limiter is what keeps the
remeshed state admissible at strong shocks (none, or a flux-corrected positive remesh on one of several positive
bases, optionally with local density bounds). Keeping the two apart means a new kernel or limiter is one entry
here, not a combined name per pair.
"""

from __future__ import annotations

from collections.abc import Callable

from .kernels import AbstractKernel, CubicBSpline, LinearHat, MPrime4
from .plain import AbstractRemesher, KernelRemesher
from .positive import EXCHANGE, PositiveRemesher

KERNELS: dict[str, Callable[[], AbstractKernel]] = {"mp4": MPrime4, "bspline4": CubicBSpline}
"""`numerics.kernel`: M'4 (third order, negative weights), the cubic B-spline (positive, smoothing)."""

LIMITERS: dict[str, Callable[[AbstractKernel], AbstractRemesher]] = {
    "none": lambda k: KernelRemesher(k),
    "positive": lambda k: PositiveRemesher(k),
    "positive_hat": lambda k: PositiveRemesher(k, base=LinearHat()),
    "positive_polar": lambda k: PositiveRemesher(k, base=(CubicBSpline(), LinearHat())),
    "bounded": lambda k: PositiveRemesher(k, bounded=True),
    "bounded_mapped": lambda k: PositiveRemesher(k, bounded=True, base=LinearHat(), diffusion=EXCHANGE),
}
"""`numerics.limiter`: none; positivity-preserving flux correction on the B-spline base; on the hat base (rest
states exact on mapped grids); B-spline in r and hat in theta (polar grids); with local density bounds (no new
extrema at contacts); bounds on the hat plus a positive exchange (exact at rest on radial and polar grids)."""

LEGACY_KERNELS: dict[str, tuple[str, str]] = {
    "mp4_positive": ("mp4", "positive"),
    "mp4_limited": ("mp4", "bounded"),
    "mp4_positive_hat": ("mp4", "positive_hat"),
    "mp4_positive_polar": ("mp4", "positive_polar"),
    "mp4_limited_mapped": ("mp4", "bounded_mapped"),
}
"""The combined names `numerics.kernel` took before the limiter had its own key: (kernel, limiter)."""


def make_remesher(kernel: str, limiter: str) -> AbstractRemesher:
    """The remesher of a kernel name and a limiter name (both checked by the config)."""
    return LIMITERS[limiter](KERNELS[kernel]())
