"""The geometry abstraction: how a uniform logical grid maps to physical space.

Remeshing needs a uniform logical grid; a geometry supplies everything that depends on the physical space:
cell centres and volumes, the mapping of a particle's physical displacement to logical cells, the differential
operators with their metric terms, the length and time scales. Geometries are static (hashable, not traced):
shapes and spacings are Python numbers, fixed at compile time.
"""

import abc
from typing import TYPE_CHECKING, ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .. import operators

if TYPE_CHECKING:  # annotation only: the hierarchy builds its blocks from these geometries
    from ..hierarchy import AxisBlock

SLAB_AXIS = "slabs"
"""Name of the mesh axis along which a decomposed grid's logical axis 0 is cut (`sharding.py`)."""


class RowWindow(eqx.Module):
    """Rows offset .. offset + count of logical axis 0: one device's slab of a decomposed grid (`sharding.py`).

    The offset is traced (every device runs the same program, `lax.axis_index` tells which slab it holds), so a
    windowed geometry computes its position-dependent constants for the whole padded grid (numpy, as without a
    window) and takes its rows with a dynamic slice.
    """

    count: int = eqx.field(static=True)
    offset: Int[Array, ""]

    def take(self, a, ghost: int, axis: int = 0) -> Array:
        """Rows offset - ghost .. offset + count + ghost of `a`, a constant over the whole padded grid's rows."""
        return jax.lax.dynamic_slice_in_dim(jnp.asarray(a), self.offset, self.count + 2 * ghost, axis)

    def preceding_sum(self, total: Array) -> Array:
        """The sum of `total` over the slabs before this one (inside `shard_map` over SLAB_AXIS)."""
        totals = jax.lax.all_gather(total, SLAB_AXIS)
        before = jnp.arange(totals.shape[0]) * self.count < self.offset
        return jnp.sum(jnp.where(before, totals, 0.0))


class BlockWindow(RowWindow):
    """The rows of a fine window that moves over the whole fine grid (`adaptive.py`): one device holds it all, and
    the volume-defect correction's radial sum starts inside it (`LevelSolver.defect_split`), not at r = 0."""

    def preceding_sum(self, total: Array) -> Array:
        return jnp.zeros_like(total)


def node_rows(window: RowWindow | None, nodes: np.ndarray) -> np.ndarray:
    """The window's rows of a whole grid's output nodes (its count + 1 corners along axis 0; a concrete offset)."""
    if window is None:
        return nodes
    start = int(window.offset)
    return nodes[start : start + window.count + 1]


class AbstractGeometry(eqx.Module):
    """A logically uniform grid of `shape` cells, padded with `ghost` layers on every side for computing."""

    window: eqx.AbstractVar[RowWindow | None]
    """The slab of rows that one device holds (`sharding.py`); None for the whole grid."""

    @property
    @abc.abstractmethod
    def name(self) -> str:
        """Config / HDF5 name of the geometry."""

    @property
    @abc.abstractmethod
    def shape(self) -> tuple[int, ...]:
        """Number of interior cells per logical axis."""

    @property
    @abc.abstractmethod
    def vector_dim(self) -> int:
        """Number of velocity components carried (Cartesian components; 1 for radial)."""

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @abc.abstractmethod
    def centres(self, ghost: int) -> Float[Array, " d *padded"]:
        """Physical cell-centre coordinates on the grid padded with `ghost` layers (Cartesian components)."""

    @abc.abstractmethod
    def output_nodes(self) -> np.ndarray:
        """Physical Cartesian coordinates of the grid's cell corners (a window's rows of them), shape
        `node_shape + (d,)` (numpy, trailing axis = component): the mesh on which viewers (ParaView, VisIt through
        `xdmf.py`) show the cell data. A 1D grid gives its n + 1 nodes along a line."""

    @abc.abstractmethod
    def output_coords(self) -> dict[str, np.ndarray]:
        """Cell-centre coordinates of the whole grid by HDF5 dataset name (numpy, of the cell shape): the names of
        the geometry's `GeometrySpec.coords` (x; x, y; r; x, y, r, theta)."""

    @abc.abstractmethod
    def map_cut(self, x: np.ndarray, y: np.ndarray) -> tuple[int, np.ndarray, str]:
        """The line along which a 2D density map is cut for its profile panel, from the cell centres x, y: the
        column j of logical axis 1, the distance along it and its label (`runner.report`)."""

    block_is_disc: eqx.AbstractClassVar[bool]
    """Whether a fine block is a disc r < R_f about the origin, given by its radius (`refinement.extent` = [R_f]),
    rather than a box given by lo, hi per axis: its interface with the coarse level is then one radius."""

    @property
    @abc.abstractmethod
    def logical_axes(self) -> tuple[tuple[float, float, int], ...]:
        """(lo, hi, n) of every logical axis, in array order: how two grids of one geometry nest."""

    @property
    @abc.abstractmethod
    def block_box(self) -> tuple[tuple[float, float, int], ...]:
        """(lo, hi, n) of the axes along which `refinement.extent` places a fine block (`hierarchy.block_cells`):
        every axis of a box, the radial axis (0, r_max, n_r) of a disc."""

    @abc.abstractmethod
    def block_spans(self, cells: tuple[tuple[int, int], ...], ratio: int) -> tuple[tuple[int, int, int, int], ...]:
        """The block along every logical axis as (ratio, start, count, n_coarse) (an `AxisBlock`), from its
        (start, stop) coarse cells along the `block_box` axes and the refinement ratio."""

    @abc.abstractmethod
    def refine(self, axes: "tuple[AxisBlock, ...]") -> "AbstractGeometry":
        """The geometry of the fine block `axes` (one `AxisBlock` per logical axis); ValueError naming
        `refinement` where this geometry cannot refine such a block."""

    @abc.abstractmethod
    def check_cut(self, count: int, ghost: int) -> None:
        """Raise ValueError naming `parallel.devices` where slabs of `count` rows of axis 0 (with `ghost` layers)
        cannot hold what this geometry needs on one slab (`sharding.py`)."""

    @abc.abstractmethod
    def volumes(self, ghost: int) -> Float[Array, " *padded"]:
        """Physical cell volumes on the padded grid (positive everywhere, ghosts included)."""

    @abc.abstractmethod
    def logical_displacement(self, delta: Float[Array, " d *padded"], ghost: int) -> Float[Array, " n *padded"]:
        """Displacement in logical cells of particles that left their cell centres by `delta` (physical)."""

    @abc.abstractmethod
    def gradient(self, f: Float[Array, " *padded"]) -> Float[Array, " d *padded"]:
        """Gradient of a cell field (vector components as carried)."""

    @abc.abstractmethod
    def divergence(self, v: Float[Array, " d *padded"]) -> Float[Array, " *padded"]:
        """Divergence of a cell vector field."""

    def diffusion(
        self, kappa: Float[Array, " *padded"], f: Float[Array, " *padded"], per_axis=None
    ) -> Float[Array, " *padded"]:
        """div(kappa grad f) in conservative face-flux form: the sum over the logical axes of their face fluxes'
        net outflow (`axis_flux`, `axis_flux_divergence`). `per_axis(kappa, a)`, if given, turns kappa into the
        conductivity along axis a (e.g. a stability cap that depends on the axis's cell length)."""
        out = None
        for a in range(self.ndim):
            k = kappa if per_axis is None else per_axis(kappa, a)
            term = self.axis_flux_divergence(self.axis_flux(k, f, a), a)
            out = term if out is None else out + term
        return out

    def axis_flux(self, kappa: Array | None, f: Array, axis: int, lead: int = 0) -> Array:
        """kappa df/dn on the faces normal to logical `axis` (face i + 1/2 stored at i; kappa averaged to the face,
        1 if None), per unit face; f may have `lead` leading (component) axes."""
        ghost = (f.shape[-1] - self.shape[-1]) // 2
        grad = operators.forward(f, axis + lead) / self.axis_spacing(axis, ghost)
        return grad if kappa is None else operators.face_average(kappa, axis) * grad

    @abc.abstractmethod
    def axis_flux_divergence(self, flux: Array, axis: int, lead: int = 0) -> Array:
        """Net outflow of a face flux through the faces normal to `axis`, per cell volume: with `axis_flux`, the
        axis-`axis` part of div(kappa grad f) in conservative form (the hyperviscosity acts axis by axis)."""

    @abc.abstractmethod
    def axis_spacing(self, axis: int, ghost: int) -> Array:
        """Physical cell length along logical `axis`, broadcastable to the padded grid."""

    @property
    def hyperviscous_axes(self) -> tuple[int, ...]:
        """The logical axes along which the acoustic hyperviscosity acts (`LevelSolver._hyperviscous`): all."""
        return tuple(range(self.ndim))

    @abc.abstractmethod
    def length_scale(self, ghost: int) -> Float[Array, " *padded"]:
        """Cell size h used by artificial viscosity and heat flux."""

    @abc.abstractmethod
    def stable_dt(self, u: Float[Array, " d *grid"], c: Float[Array, " *grid"], mask=None) -> Float[Array, ""]:
        """Largest dt with (|u| + c) dt / h <= 1 in every logical direction (interior cells; those in `mask`)."""

    def filter_sources(self, s_vec: Array, s_scalars: Array, ghost: int) -> tuple[Array, Array]:
        """Filter source fields where the grid resolves finer than it can advance stably (polar: near the
        origin); the identity elsewhere. s_vec: (d, *padded); s_scalars: (q, *padded)."""
        return s_vec, s_scalars

    def filter_state(self, rho: Array, mom: Array, ener: Array) -> tuple[Array, Array, Array]:
        """Filter the new interior state where the grid resolves finer than it can advance stably (polar: the
        rings near the origin); the identity elsewhere."""
        return rho, mom, ener

    operator_radius: eqx.AbstractClassVar[int]
    """Radius of `gradient` / `divergence` / `diffusion` (cells)."""

    limiter_splits_by_flux: ClassVar[bool] = False
    """Whether a positive remesh on this grid splits its limiter between the axes by their fluxes
    (`runner.remesher_for`); Cartesian grids keep the equal split, which gave the smaller Noh error there
    (docs/design-decisions.md, "Positivity-preserving remesh by flux correction")."""

    @property
    def corrects_volume_defect(self) -> bool:
        """Whether the remeshed quantities get the conservative volume-defect correction (`remeshing/volume_defect.py`):
        on grids whose cell volumes vary with r (polar, cylindrical and spherical radial), where remeshing does
        not keep a uniform state; Cartesian grids keep it without."""
        return False

    def preceding_defect(self, total: Array) -> Array | None:
        """The volume defect of the rows before this slab's, from this slab's `total` (None: the whole grid,
        which starts at r = 0)."""
        return None if self.window is None else self.window.preceding_sum(total)


def _masked(rate: Array, mask) -> Array:
    """Rates outside `mask` (None: everywhere inside) set to zero, so they do not limit dt."""
    return rate if mask is None else jnp.where(mask, rate, 0.0)


def rows(window: RowWindow | None, a, ghost: int, axis: int = 0):
    """`a` itself without a window (numpy stays numpy), else the window's rows of it."""
    return a if window is None else window.take(a, ghost, axis)
