"""polar2d: (r, theta) cells mapped to a uniform logical grid for remeshing.

Cells are centred at r_i = (i + 1/2) dr (no node at r = 0) and theta_j = (j + 1/2) dtheta over the whole
circle. Particles move in Cartesian coordinates and are mapped back to logical (r, theta) displacements in the
frame of their own cell, with a signed radius: a particle that crosses the origin gets r < 0 at the same angle,
which is the same point as |r| at theta + pi. Ghost rows below r = 0 are rows 0, 1, ... rotated by pi (the
`AxisFold` boundary), so gathering from them is the fold of deposits through the origin and conserves mass.

Divergence and diffusion are finite volumes with straight (chord) radial faces of length 2 |r| sin(dtheta / 2)
and radial faces' normals e_r(theta_j): then the faces of every cell close exactly (sum of n dA = 0), so a
uniform velocity has no divergence (free-stream preservation to round-off), and the face at r = 0 has zero
length (zero flux through the origin). The gradient is centred in r and theta (zero for a uniform pressure).
Vectors are in Cartesian components. For a field that depends on r only, every operator equals radial1d's
(k = 2) to round-off, so the polar run of a symmetric scene is its 1D model's (tested).
Operators are exact on the physical rows; ghost-row values are replaced by their images (see `AxisFold`).
"""

import math
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from .. import operators
from ..boundary import set_slab
from ..errors import InputError
from ..operators import component_sum
from .base import AbstractGeometry, RowWindow, _masked, node_rows, rows
from .registry import GeometrySpec, GridKey


class Polar(AbstractGeometry):
    """n_r x n_theta cells on the disc of radius r_max (n_theta even, for the fold through the origin). With a
    `window`, the annulus of rows that one device holds (`sharding.py`); n_r and r_max still describe the disc."""

    n_r: int
    n_theta: int
    r_max: float
    window: RowWindow | None = None

    operator_radius = operators.CENTRAL_RADIUS
    block_is_disc = True
    limiter_splits_by_flux: ClassVar[bool] = True
    """A symmetric flow moves along r only, so the positive remesh splits its limiter by the axes' fluxes: the
    run is then its radial1d model (`remeshing.positive.axis_shares`)."""

    def __check_init__(self):
        if self.n_theta % 2:
            raise InputError(f"grid.n_theta: must be even (fold through the origin), got {self.n_theta}")

    @property
    def name(self) -> str:
        return "polar2d"

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.n_r if self.window is None else self.window.count, self.n_theta)

    @property
    def vector_dim(self) -> int:
        return 2

    @property
    def dr(self) -> float:
        return self.r_max / self.n_r

    @property
    def dtheta(self) -> float:
        return 2.0 * math.pi / self.n_theta

    def _r(self, ghost: int) -> np.ndarray:
        return (np.arange(-ghost, self.n_r + ghost) + 0.5) * self.dr

    def _theta(self, ghost: int) -> np.ndarray:
        return (np.arange(-ghost, self.n_theta + ghost) + 0.5) * self.dtheta

    def _ghost_of(self, a) -> int:
        return (a.shape[-1] - self.n_theta) // 2

    def _basis(self, ghost: int, offset: float = 0.0):
        """Unit vectors e_r, e_theta at theta_j + offset * dtheta, shape (2, 1, n_theta_padded)."""
        th = self._theta(ghost) + offset * self.dtheta
        e_r = np.stack([np.cos(th), np.sin(th)])[:, None, :]
        e_t = np.stack([-np.sin(th), np.cos(th)])[:, None, :]
        return jnp.asarray(e_r), jnp.asarray(e_t)

    def centres(self, ghost: int):
        r = self._r(ghost)[:, None]
        th = self._theta(ghost)[None, :]
        return jnp.asarray(rows(self.window, np.stack([r * np.cos(th), r * np.sin(th)]), ghost, 1))

    def output_nodes(self) -> np.ndarray:
        """The corners at r = i dr, theta = j dtheta (i = 0 .. n_r, j = 0 .. n_theta) of the whole disc (a window's
        rows of them), shape (n_r + 1, n_theta + 1, 2). The last column repeats the first (theta = 2 pi is theta =
        0, bit for bit), so the seam is closed and a viewer shows a full disc; the first row is the origin (the
        first ring's cells are triangles)."""
        r = np.arange(self.n_r + 1)[:, None] * self.dr
        theta = (np.arange(self.n_theta + 1) % self.n_theta)[None, :] * self.dtheta
        return node_rows(self.window, np.stack([r * np.cos(theta), r * np.sin(theta)], axis=-1))

    def output_coords(self) -> dict[str, np.ndarray]:
        x = np.asarray(self.centres(0))
        theta = np.broadcast_to(np.arctan2(x[1], x[0]) % (2 * np.pi), self.shape)
        return {"x": x[0], "y": x[1], "r": np.hypot(x[0], x[1]), "theta": theta}

    def map_cut(self, x, y):
        """The first theta column: the profile along r."""
        return 0, np.hypot(x[:, 0], y[:, 0]), "r (along the first theta column)"

    @property
    def logical_axes(self):
        return ((0.0, self.r_max, self.n_r), (0.0, 2.0 * math.pi, self.n_theta))

    @property
    def block_box(self):
        return ((0.0, self.r_max, self.n_r),)

    def block_spans(self, cells, ratio):
        """r < R_f refined `ratio` times in r, over the whole circle (theta not refined)."""
        ((_, count),) = cells
        return ((ratio, 0, count, self.n_r), (1, 0, self.n_theta, self.n_theta))

    def refine(self, axes):
        r_ax, t_ax = axes
        if r_ax.start != 0 or t_ax.ratio != 1:
            raise InputError("refinement: a polar fine block is a disc r < R_f, refined in r only")
        return Polar(r_ax.n_fine, self.n_theta, r_ax.count * self.dr)

    def check_cut(self, count, ghost):
        """The rings of the pole filter, and their ghost layers, lie on the first slab (`_lowpass`)."""
        pole = self.pole_rows(ghost)
        if pole.size and pole[-1] >= count:  # padded row index = rings from the origin + ghost layers
            raise InputError(
                f"parallel.devices: the pole filter's {int(pole[-1]) - ghost + 1} rings and their {ghost} "
                f"ghost layers must lie on the first slab, which has {count} rings: use fewer devices"
            )

    def volumes(self, ghost: int):
        r = np.abs(self._r(ghost))[:, None]
        vol = np.broadcast_to(r * self.dr * self.dtheta, (r.shape[0], self.n_theta + 2 * ghost)).copy()
        return jnp.asarray(rows(self.window, vol, ghost))

    def _operator_volumes(self, ghost: int):
        """What the face sums are divided by: 2 |r| dr sin(dtheta / 2), the sector area r dr dtheta times
        sin(dtheta / 2) / (dtheta / 2), consistent with the chord faces (the divergence of u = x is then exactly
        2, as on radial1d; with the sector area it is 0.05 % short at dtheta = 6 degrees). Masses use the sector
        area (`volumes`), which tiles the disc exactly."""
        return self.volumes(ghost) * (2.0 * math.sin(0.5 * self.dtheta) / self.dtheta)

    def _chord(self, ghost: int):
        """Length of the radial face i + 1/2 (a chord), shape (n_r_padded, 1)."""
        r_face = np.abs(self._r(ghost) + 0.5 * self.dr)
        return jnp.asarray(rows(self.window, 2.0 * r_face * math.sin(0.5 * self.dtheta), ghost))[:, None]

    def logical_displacement(self, delta, ghost):
        e_r, e_t = self._basis(ghost)
        x = self.centres(ghost) + delta
        a = component_sum(x * e_r)
        b = component_sum(x * e_t)
        side = jnp.where(a < 0.0, -1.0, 1.0)
        r_new = side * jnp.sqrt(a**2 + b**2)
        phi = jnp.arctan2(side * b, jnp.abs(a))
        r_old = jnp.asarray(rows(self.window, self._r(ghost), ghost))[:, None]
        lam = jnp.stack([(r_new - r_old) / self.dr, phi / self.dtheta])
        lowpass = self._lowpass(ghost)
        # Near the origin a particle's angular move of lam_theta cells carries its Cartesian momentum into the
        # next angle, where it has a tangential part: a feedback (gain ~ |u_r| dt / (10 r dtheta) per step) that
        # grows from round-off at the first ring. The pole filter on the displacements removes it.
        return lam if lowpass is None else lowpass(lam)[0]

    def _face_sums(self, radial_flux, angular_flux, ghost):
        """Net outflow from r-faces (flux per unit chord) and theta-faces (flux per unit length)."""
        out = operators.face_divergence(self._chord(ghost) * radial_flux, 0)
        return out + operators.face_divergence(self.dr * angular_flux, 1)

    def divergence(self, v):
        g = self._ghost_of(v)
        e_r, _ = self._basis(g)
        _, e_t_face = self._basis(g, 0.5)
        v_r = component_sum(operators.face_average(v, 1) * e_r)
        v_t = component_sum(operators.face_average(v, 2) * e_t_face)
        return self._face_sums(v_r, v_t, g) / self._operator_volumes(g)

    def gradient(self, f):
        """Centred differences in r and theta, (df/dr) e_r + (1 / r)(df/dtheta) e_theta (signed r in the ghost
        rows, which lie across the origin): zero for a uniform f, and for f(r) the radial1d gradient exactly
        (the finite-volume form adds (f_i+1 - 2 f_i + f_i-1) / 4r, which doubles the first ring's gradient)."""
        g = self._ghost_of(f)
        e_r, e_t = self._basis(g)
        r = jnp.asarray(rows(self.window, self._r(g), g))[:, None]
        return operators.central(f, 0, self.dr) * e_r + operators.central(f, 1, self.dtheta) / r * e_t

    @property
    def corrects_volume_defect(self) -> bool:
        return True

    def axis_flux_divergence(self, flux, axis, lead=0):
        g = self._ghost_of(flux)
        face = self._chord(g) * flux if axis == 0 else self.dr * flux
        return operators.face_divergence(face, axis + lead) / self._operator_volumes(g)

    @property
    def hyperviscous_axes(self):
        """r only: the theta curvature of the Cartesian components of a radial flow is not zero (the run of a
        symmetric scene would no longer be its radial1d model to round-off), and near the origin the theta cells
        are not bounded by the acoustic limit (`stable_dt`)."""
        return (0,)

    def axis_spacing(self, axis, ghost):
        if axis == 0:
            return jnp.asarray(self.dr)
        return jnp.asarray(rows(self.window, np.abs(self._r(ghost)), ghost))[:, None] * self.dtheta

    def pole_rows(self, ghost: int) -> np.ndarray:
        """Rows of the padded whole disc (ghost layers first) that the pole filter touches: those whose arc
        r dtheta is shorter than dr."""
        return np.nonzero(self._keep(ghost) < self.n_theta // 2)[0]

    def _keep(self, ghost: int) -> np.ndarray:
        n = self.n_theta
        r = np.abs(self._r(ghost))
        return np.clip(np.floor(0.5 * n * r * self.dtheta / self.dr), 1, n // 2).astype(int)

    def _lowpass(self, ghost: int):
        """The pole filter: on rings whose arc r dtheta is shorter than dr, keep the angular Fourier modes
        m <= (n_theta / 2) (r dtheta / dr) (at least m = 0, 1); None where no ring needs it.

        The filter takes several fields and returns them filtered, their rings stacked into one transform pair:
        the rings are a few rows, so each transform's cost is its call's, not its size's.

        With a window, the filtered rows must lie on the first slab (offset 0, checked when the grid is
        decomposed); the other slabs leave their rows as they are."""
        n, g = self.n_theta, ghost
        keep = self._keep(g)
        band_rows = self.pole_rows(g)
        if band_rows.size == 0:
            return None
        if self.window is not None and band_rows[-1] >= self.window.count:
            raise ValueError(f"the pole filter's {band_rows[-1] + 1} padded rows do not fit the first slab")
        mask = jnp.asarray((np.arange(n // 2 + 1)[None, :] <= keep[band_rows][:, None]).astype(float))
        band = slice(band_rows[0], band_rows[-1] + 1)

        def lowpass(*arrays):
            rings = [a[..., band, g : g + n] for a in arrays]
            stacked = jnp.concatenate([f.reshape((-1,) + f.shape[-2:]) for f in rings])
            spec = jnp.fft.rfft(stacked, axis=-1)
            filtered = jnp.fft.irfft(spec * mask.astype(spec.dtype), n=n, axis=-1)
            out, start = [], 0
            for a, f in zip(arrays, rings, strict=True):
                count = math.prod(f.shape[:-2])
                ring = filtered[start : start + count].reshape(f.shape)
                start += count
                if g:  # the theta ghost columns stay periodic images of the filtered ring
                    ring = jnp.concatenate([ring[..., n - g :], ring, ring[..., :g]], axis=-1)
                if self.window is not None:
                    ring = jnp.where(self.window.offset == 0, ring, a[..., band, :])
                out.append(set_slab(a, (slice(None),) * (a.ndim - 2) + (band,), ring))
            return tuple(out)

        return lowpass

    def filter_sources(self, s_vec, s_scalars, ghost):
        """Pole filter of the sources (radial and angular components for vectors).

        Without it the angular acoustic modes of the first rings, whose arcs are 20 times shorter than dr at
        dtheta = 6 degrees, violate their CFL limit at the paper's dt and grow from round-off within a few steps
        of cold Noh (docs/design-decisions.md, "The pole filter near the polar origin"). Modes 0 and 1 are always
        kept, so a ring's net force and energy source are unchanged (conservative), and symmetric flow is not
        altered.
        """
        lowpass = self._lowpass(ghost)
        if lowpass is None:
            return s_vec, s_scalars
        e_r, e_t = self._basis(ghost)
        comp_r, comp_t, s_scalars = lowpass(component_sum(s_vec * e_r), component_sum(s_vec * e_t), s_scalars)
        return comp_r * e_r + comp_t * e_t, s_scalars

    def filter_state(self, rho, mom, ener):
        """The pole filter on the conserved state of the rings near the origin (modes 0 and 1 kept: each
        ring's mass, Cartesian momentum and energy are unchanged)."""
        lowpass = self._lowpass(0)
        if lowpass is None:
            return rho, mom, ener
        e_r, e_t = self._basis(0)
        rho, m_r, m_t, ener = lowpass(rho, component_sum(mom * e_r), component_sum(mom * e_t), ener)
        return rho, m_r * e_r + m_t * e_t, ener

    def length_scale(self, ghost):
        return jnp.full((self.shape[0] + 2 * ghost, self.n_theta + 2 * ghost), self.dr)

    def stable_dt(self, u, c, mask=None):
        """Radial acoustic limit plus angular advection (particles must not cross a cell in theta).

        The angular acoustic limit c dt < r dtheta is not imposed: at the first ring it would force dt 20 times
        below the paper's (dr = 1/400, dtheta = 6 degrees, dt = 5e-4).
        """
        e_r, e_t = self._basis(0)
        u_r = component_sum(u * e_r)
        u_t = component_sum(u * e_t)
        r = jnp.asarray(rows(self.window, self._r(0), 0))[:, None]
        rate = (jnp.abs(u_r) + c) / self.dr + jnp.abs(u_t) / (r * self.dtheta)
        return 1.0 / jnp.max(_masked(rate, mask))


def _yt_axes(nodes, grid) -> tuple[str, list[list[float]]]:
    """yt's "polar" geometry, (r, theta, z): the nodes' outer radius, the full turn, one cell on [0, 1] in z."""
    nodes = np.asarray(nodes)
    return "polar", [[0.0, float(np.hypot(nodes[..., 0], nodes[..., 1]).max())], [0.0, 2 * math.pi], [0.0, 1.0]]


SPEC = GeometrySpec(
    name="polar2d",
    description="the disc r < r_max in (r, theta) cells, cell-centred in r, theta periodic",
    dim=2,
    n_axes=1,
    keys={
        "r_max": GridKey("float", "outer radius", gt=0),
        "n_theta": GridKey("int", "angular cells (even: the fold through the origin)", ge=8, multiple_of=2),
    },
    build=lambda g: Polar(g.n[0], g.n_theta, g.r_max),
    coords=("x", "y", "r", "theta"),
    example={"n": [8], "r_max": 1.0, "n_theta": 8},
    mapped=True,
    yt_axes=_yt_axes,
)
