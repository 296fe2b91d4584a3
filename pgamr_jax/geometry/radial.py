"""radial1d: the 1D model of a planar (k = 1), cylindrical (k = 2) or spherical (k = 3) symmetric scene.

Cells r_i = (i + 1/2) dr on [0, r_max]; the carried velocity is the radial component. Ghost rows below r = 0
sit at signed radii r < 0 and mirror the first rows (a reflecting centre), so what a particle deposits across
the centre folds back and mass is conserved. Volumes are exact shells, omega_k (r_out^k - r_in^k) / k, so the
finite-volume divergence of u = r is exactly k; the flux through r = 0 is zero because the area there is.
"""

import math

import jax.numpy as jnp
import numpy as np

from .. import operators
from ..errors import InputError
from .base import AbstractGeometry, RowWindow, _masked, node_rows, rows
from .registry import GeometrySpec, GridKey

_OMEGA = {1: 1.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
RADIAL_K: tuple[int, ...] = tuple(_OMEGA)
"""Radial symmetry index k: 1 planar, 2 cylindrical, 3 spherical."""


class Radial(AbstractGeometry):
    """n cells of width r_max / n, symmetry k (1 planar, 2 cylindrical, 3 spherical). With a `window`, the
    slab of cells that one device holds (`sharding.py`); n and r_max still describe the whole line."""

    n: int
    r_max: float
    k: int
    window: RowWindow | None = None

    operator_radius = operators.CENTRAL_RADIUS
    block_is_disc = True

    def __check_init__(self):
        if self.k not in _OMEGA:
            raise InputError(f"grid.k: must be 1, 2 or 3, got {self.k}")

    @property
    def name(self) -> str:
        return "radial1d"

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.n if self.window is None else self.window.count,)

    @property
    def vector_dim(self) -> int:
        return 1

    @property
    def dr(self) -> float:
        return self.r_max / self.n

    def _radii(self, ghost: int) -> np.ndarray:
        return (np.arange(-ghost, self.n + ghost) + 0.5) * self.dr

    def _area(self, r) -> np.ndarray:
        """Area of the sphere/cylinder/plane at radius |r| (per unit length / angle as omega_k says)."""
        return _OMEGA[self.k] * np.abs(r) ** (self.k - 1)

    def centres(self, ghost: int):
        return jnp.asarray(rows(self.window, self._radii(ghost), ghost))[None]

    def output_nodes(self) -> np.ndarray:
        """The cell faces r = i dr (i = 0 .. n) along a line, shape (n + 1, 1)."""
        return node_rows(self.window, (np.arange(self.n + 1) * self.dr)[:, None])

    def output_coords(self) -> dict[str, np.ndarray]:
        return {"r": np.asarray(self.centres(0))[0]}

    def map_cut(self, x, y):
        raise ValueError("radial1d is one-dimensional: it has no density map")

    @property
    def logical_axes(self):
        return ((0.0, self.r_max, self.n),)

    @property
    def block_box(self):
        return ((0.0, self.r_max, self.n),)

    def block_spans(self, cells, ratio):
        ((_, count),) = cells
        return ((ratio, 0, count, self.n),)

    def refine(self, axes):
        (ax,) = axes
        if ax.start != 0:
            raise InputError("refinement: a radial fine block starts at r = 0")
        return Radial(ax.n_fine, ax.count * self.dr, self.k)

    def check_cut(self, count, ghost):
        pass

    def volumes(self, ghost: int):
        r = np.abs(self._radii(ghost))
        outer, inner = r + 0.5 * self.dr, np.abs(r - 0.5 * self.dr)
        return jnp.asarray(rows(self.window, _OMEGA[self.k] * (outer**self.k - inner**self.k) / self.k, ghost))

    def _ghost_of(self, a) -> int:
        return (a.shape[-1] - self.shape[0]) // 2

    def _faces(self, like) -> jnp.ndarray:
        """Area of face i + 1/2 on the padded grid (same length as `like`)."""
        ghost = self._ghost_of(like)
        return jnp.asarray(rows(self.window, self._area(self._radii(ghost) + 0.5 * self.dr), ghost))

    def logical_displacement(self, delta, ghost):
        return delta / self.dr

    def gradient(self, f):
        return operators.central(f, 0, self.dr)[None]

    def divergence(self, v):
        ghost = self._ghost_of(v)
        flux = self._faces(v[0]) * operators.face_average(v[0], 0)
        return operators.face_divergence(flux, 0) / self.volumes(ghost)

    @property
    def corrects_volume_defect(self) -> bool:
        return self.k > 1

    def axis_flux_divergence(self, flux, axis, lead=0):
        return operators.face_divergence(self._faces(flux) * flux, lead) / self.volumes(self._ghost_of(flux))

    def axis_spacing(self, axis, ghost):
        return jnp.asarray(self.dr)

    def length_scale(self, ghost):
        return jnp.full((self.shape[0] + 2 * ghost,), self.dr)

    def stable_dt(self, u, c, mask=None):
        return self.dr / jnp.max(_masked(jnp.abs(u[0]) + c, mask))


def _yt_axes(nodes, grid) -> tuple[str, list[list[float]]]:
    """yt's geometry of the symmetry k (1 planar, 2 cylindrical as yt's "polar", 3 spherical), one cell in the
    other axes. yt's "cylindrical" is not used: its dz is the theta width, so its cell volumes come out 2 pi too
    large with z on [0, 1]."""
    r_max = float(np.asarray(nodes)[..., 0].max())
    k = int(grid.get("k", 2))
    if k == 1:
        return "cartesian", [[0.0, r_max], [0.0, 1.0], [0.0, 1.0]]
    if k == 2:
        return "polar", [[0.0, r_max], [0.0, 2 * math.pi], [0.0, 1.0]]
    return "spherical", [[0.0, r_max], [0.0, math.pi], [0.0, 2 * math.pi]]


SPEC = GeometrySpec(
    name="radial1d",
    description="the 1D model of a planar (k = 1), cylindrical (k = 2) or spherical (k = 3) symmetric scene",
    dim=1,
    n_axes=1,
    keys={
        "r_max": GridKey("float", "outer radius", gt=0),
        "k": GridKey("int", "1 planar, 2 cylindrical, 3 spherical", choices=RADIAL_K, default=2),
    },
    build=lambda g: Radial(g.n[0], g.r_max, g.k),
    coords=("r",),
    example={"n": [8], "r_max": 1.0},
    mapped=True,
    yt_axes=_yt_axes,
)
