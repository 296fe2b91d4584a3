"""Matplotlib figures of pgamr-jax results (plain numpy in, PNG files out; no JAX).

Why: every scene and convergence study needs the same few pictures (1D profiles against an exact
solution, 2D runs plotted against radius, 2D density maps with a 1D cut), drawn identically.

Only the object-oriented API (:class:`matplotlib.figure.Figure`) is used: importing this module and
calling its functions never touches ``matplotlib.pyplot`` nor the global backend, and no figure is
registered anywhere, so loops do not accumulate figures. Each ``*_figure`` function returns one
Figure (a notebook displays it); each ``plot_*`` function saves that figure as a PNG at :data:`DPI`
and then clears it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = [
    "DPI",
    "MAP_CUT_FIGSIZE",
    "MAP_FIGSIZE",
    "PANEL_FIGSIZE",
    "plot_history",
    "map_figure",
    "plot_map",
    "plot_profiles",
    "plot_scatter_radial",
    "profiles_figure",
    "save",
    "scatter_radial_figure",
]

#: Resolution of every saved PNG.
DPI = 120
#: Size (inches) of the 2x2 rho/u/p/e figures.
PANEL_FIGSIZE: tuple[float, float] = (10.0, 8.0)
#: Size (inches) of a density map alone, and of a map with its 1D cut.
MAP_FIGSIZE: tuple[float, float] = (6.4, 5.2)
MAP_CUT_FIGSIZE: tuple[float, float] = (12.0, 5.2)

_PANELS: tuple[tuple[str, str], ...] = (
    ("rho", r"density $\rho$"),
    ("u", "velocity $u$"),
    ("p", "pressure $p$"),
    ("e", "specific internal energy $e$"),
)
_LEVEL_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:cyan")
_NUMERICAL_COLOUR = "tab:blue"
_AVERAGE_COLOUR = "tab:red"
_EXACT_COLOUR = "black"


def _level_colour(k: int) -> str:
    """Colour of level ``k`` (cycled)."""
    return _LEVEL_COLOURS[k % len(_LEVEL_COLOURS)]


def save(fig: Figure, path: str | os.PathLike[str]) -> None:
    """Save ``fig`` as PNG (creating the parent directory) and release it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(path, dpi=DPI, format="png")
    finally:
        fig.clear()


def _flat(values: np.ndarray, n: int, name: str) -> np.ndarray:
    """Return ``values`` as a 1D float array of length ``n``."""
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size != n:
        raise ValueError(f"{name} has {arr.size} values, expected {n}")
    return arr


def _masks(masks: Sequence[np.ndarray] | None, n: int, name: str) -> list[np.ndarray] | None:
    """Check per-level boolean masks over ``n`` points."""
    if masks is None:
        return None
    out = [np.asarray(m, dtype=bool).reshape(-1) for m in masks]
    for k, m in enumerate(out):
        if m.size != n:
            raise ValueError(f"{name}[{k}] has {m.size} entries, expected {n}")
    return out


def _panel_axes(fig: Figure) -> list[Axes]:
    """The four rho/u/p/e axes of a 2x2 figure, row by row."""
    return list(fig.subplots(2, 2, squeeze=False).ravel())


def _finish_panel(ax: Axes, label: str, xlabel: str) -> None:
    """Label one panel and add its legend if anything is labelled."""
    ax.set_title(label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(label.split()[-1])
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")


def _plot_exact(ax: Axes, key: str, exact: Mapping[str, np.ndarray] | None, x_exact: np.ndarray, zorder: float) -> None:
    """Draw the exact solution of ``key`` on ``x_exact`` as a solid line sorted by abscissa, if given."""
    if exact is None or key not in exact:
        return
    ye = _flat(exact[key], x_exact.size, f"exact[{key!r}]")
    order = np.argsort(x_exact, kind="stable")
    ax.plot(x_exact[order], ye[order], "-", color=_EXACT_COLOUR, lw=1.4, label="exact", zorder=zorder)


def profiles_figure(
    x: np.ndarray,
    fields: Mapping[str, np.ndarray],
    exact: Mapping[str, np.ndarray] | None = None,
    x_exact: np.ndarray | None = None,
    title: str = "",
    xlabel: str = "x",
    markers_by_level: Sequence[np.ndarray] | None = None,
    interfaces: Sequence[float] = (),
) -> Figure:
    """A 2x2 figure of rho, u, p, e against ``x`` (missing keys skipped), with exact lines.

    ``markers_by_level``: optional boolean masks over the points, one per level; each level is then
    drawn in its own colour and labelled "level k". ``interfaces``: positions of level interfaces, drawn as
    vertical dashed lines.
    """
    xs = np.asarray(x, dtype=float).reshape(-1)
    n = xs.size
    xe = xs if x_exact is None else np.asarray(x_exact, dtype=float).reshape(-1)
    masks = _masks(markers_by_level, n, "markers_by_level")
    order = np.argsort(xs, kind="stable")
    fig = Figure(figsize=PANEL_FIGSIZE, dpi=DPI, layout="constrained")
    for ax, (key, label) in zip(_panel_axes(fig), _PANELS, strict=True):
        if key not in fields:
            ax.set_axis_off()
            continue
        y = _flat(fields[key], n, f"fields[{key!r}]")
        if masks is None:
            ax.plot(xs[order], y[order], "-o", color=_NUMERICAL_COLOUR, lw=0.6, ms=2.5, label="numerical")
        else:
            for k, m in enumerate(masks):
                ax.plot(xs[m], y[m], "o", ls="none", ms=3, color=_level_colour(k), label=f"level {k}")
        _plot_exact(ax, key, exact, xe, zorder=1.5)  # under the points
        for i, xi in enumerate(interfaces):
            ax.axvline(float(xi), color="0.3", ls="--", lw=1.0, label="interface" if i == 0 else None)
        _finish_panel(ax, label, xlabel)
    fig.suptitle(title or "profiles")
    return fig


def plot_profiles(path: str | os.PathLike[str], *args, **kwargs) -> None:
    """Save `profiles_figure(*args, **kwargs)` as a PNG at `path`."""
    save(profiles_figure(*args, **kwargs), path)


def _radial_average(r: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Average ``y`` over cells of equal radius (polar grids) or over histogram bins of ``r``."""
    n = r.size
    if n == 0:
        return r, y
    order = np.argsort(r, kind="stable")
    rs, ys = r[order], y[order]
    tol = 1e-9 * max(float(np.max(np.abs(rs))), np.finfo(float).tiny)
    ids = np.concatenate(([0], np.cumsum(np.diff(rs) > tol)))
    nbins = int(ids[-1]) + 1
    if nbins > max(n // 2, 1):  # radii mostly distinct (e.g. Cartesian grid): bin them
        nbins = int(np.clip(np.sqrt(n), 1, 200))
        edges = np.histogram_bin_edges(rs, bins=nbins)
        ids = np.clip(np.searchsorted(edges, rs, side="right") - 1, 0, nbins - 1)
    counts = np.bincount(ids, minlength=nbins)
    keep = counts > 0
    r_mean = np.bincount(ids, weights=rs, minlength=nbins)[keep] / counts[keep]
    y_mean = np.bincount(ids, weights=ys, minlength=nbins)[keep] / counts[keep]
    return r_mean, y_mean


def scatter_radial_figure(
    r: np.ndarray,
    fields: Mapping[str, np.ndarray],
    exact: Mapping[str, np.ndarray] | None = None,
    r_exact: np.ndarray | None = None,
    title: str = "",
    level_masks: Sequence[np.ndarray] | None = None,
    interfaces: Sequence[float] = (),
) -> Figure:
    """A 2x2 rho/u/p/e figure of a 2D run against radius.

    All cells are a light scatter (coloured per level when ``level_masks`` is given), the angle
    average is a line, the exact solution (on ``r_exact``, default ``r``) a solid line, and each of
    ``interfaces`` (the radii where the levels meet: one for a disc block, two for a window) a vertical dashed line.
    """
    rs = np.asarray(r, dtype=float).reshape(-1)
    n = rs.size
    re = rs if r_exact is None else np.asarray(r_exact, dtype=float).reshape(-1)
    masks = _masks(level_masks, n, "level_masks")
    fig = Figure(figsize=PANEL_FIGSIZE, dpi=DPI, layout="constrained")
    for ax, (key, label) in zip(_panel_axes(fig), _PANELS, strict=True):
        if key not in fields:
            ax.set_axis_off()
            continue
        y = _flat(fields[key], n, f"fields[{key!r}]")
        if masks is None:
            ax.plot(rs, y, ".", ls="none", ms=2, color="0.55", alpha=0.4, label="cells")
        else:
            for k, m in enumerate(masks):
                ax.plot(rs[m], y[m], ".", ls="none", ms=2, color=_level_colour(k), alpha=0.4, label=f"level {k}")
        ra, ya = _radial_average(rs, y)
        ax.plot(ra, ya, "-", color=_AVERAGE_COLOUR, lw=1.2, label="angle average", zorder=2)
        _plot_exact(ax, key, exact, re, zorder=3)  # over the light scatter
        for i, edge in enumerate(interfaces):
            ax.axvline(float(edge), color="0.3", ls="--", lw=1.0, label="interface" if i == 0 else None)
        _finish_panel(ax, label, "r")
    fig.suptitle(title or "radial profiles")
    return fig


def plot_scatter_radial(path: str | os.PathLike[str], *args, **kwargs) -> None:
    """Save `scatter_radial_figure(*args, **kwargs)` as a PNG at `path`."""
    save(scatter_radial_figure(*args, **kwargs), path)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges from 1D monotone cell centres (midpoints, ends extrapolated)."""
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate(([2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]))


def _strictly_monotone(v: np.ndarray) -> bool:
    """True if the 1D array ``v`` is strictly increasing or strictly decreasing."""
    d = np.diff(v)
    return bool(np.all(d > 0) or np.all(d < 0))


def _is_rectilinear(x: np.ndarray, y: np.ndarray) -> bool:
    """True if x varies along one axis only, y along the other, both monotone."""
    for ax_x in (0, 1):
        ax_y = 1 - ax_x
        x1, y1 = x.take(0, axis=ax_y), y.take(0, axis=ax_x)
        if (
            np.array_equal(x, np.broadcast_to(np.expand_dims(x1, ax_y), x.shape))
            and np.array_equal(y, np.broadcast_to(np.expand_dims(y1, ax_x), y.shape))
            and _strictly_monotone(x1)
            and _strictly_monotone(y1)
        ):
            return True
    return False


def _polar_corners(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Cartesian cell corners of a structured polar grid centred at the origin, else None."""
    if min(x.shape) < 2:
        return None
    r = np.hypot(x, y)
    theta = np.arctan2(y, x)
    tol = 1e-8 * max(float(r.max()), np.finfo(float).tiny)
    for ax_r in (0, 1):
        ax_t = 1 - ax_r
        r1 = r.take(0, axis=ax_t)
        t1 = np.unwrap(theta.take(0, axis=ax_r))
        dt = np.angle(np.exp(1j * (theta - np.expand_dims(theta.take(0, axis=ax_r), ax_r))))
        if not (
            np.all(np.abs(r - np.expand_dims(r1, ax_t)) <= tol)
            and np.all(np.abs(dt)[np.broadcast_to(np.expand_dims(r1, ax_t), r.shape) > tol] <= 1e-8)
            and _strictly_monotone(r1)
            and _strictly_monotone(t1)
        ):
            continue
        r_edges = np.maximum(_edges(r1), 0.0)
        t_edges = _edges(t1)
        if ax_r == 0:
            rr, tt = np.meshgrid(r_edges, t_edges, indexing="ij")
        else:
            tt, rr = np.meshgrid(t_edges, r_edges, indexing="ij")
        return rr * np.cos(tt), rr * np.sin(tt)
    return None


def map_figure(
    x: np.ndarray,
    y: np.ndarray,
    rho: np.ndarray,
    title: str = "",
    cut: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None,
    cut_label: str = "",
) -> Figure:
    """A 2D density map from cell-centre ``x``, ``y`` (Cartesian or polar grids).

    Rectilinear grids use ``pcolormesh(shading="nearest")``, structured polar grids centred at the
    origin a quadrilateral mesh of their true cell corners, anything else ``tripcolor``. When
    ``cut = (s, rho_num, rho_exact_or_None)`` is given, a second panel shows that 1D cut.
    """
    x, y, rho = (np.asarray(a, dtype=float) for a in (x, y, rho))
    if x.ndim == 1 and y.ndim == 1 and rho.ndim == 2 and rho.shape == (x.size, y.size):
        x, y = np.meshgrid(x, y, indexing="ij")
    if x.shape != rho.shape or y.shape != rho.shape:
        raise ValueError(f"x {x.shape}, y {y.shape} and rho {rho.shape} must have the same shape")
    fig = Figure(figsize=MAP_CUT_FIGSIZE if cut is not None else MAP_FIGSIZE, dpi=DPI, layout="constrained")
    axes = fig.subplots(1, 2 if cut is not None else 1, squeeze=False).ravel()
    ax = axes[0]
    mesh = None
    if rho.ndim == 2 and min(rho.shape) >= 2:
        if _is_rectilinear(x, y):
            mesh = ax.pcolormesh(x, y, rho, shading="nearest", cmap="viridis")
        elif (corners := _polar_corners(x, y)) is not None:
            mesh = ax.pcolormesh(corners[0], corners[1], rho, shading="flat", cmap="viridis")
    if mesh is None:
        mesh = ax.tripcolor(x.ravel(), y.ravel(), rho.ravel(), shading="gouraud", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=r"$\rho$")
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(title or "density")
    if cut is not None:
        s, num, ex = cut
        s = np.asarray(s, dtype=float).reshape(-1)
        ax2 = axes[1]
        ax2.plot(
            s,
            _flat(num, s.size, "cut numerical"),
            "o",
            ls="none",
            ms=3,
            color=_NUMERICAL_COLOUR,
            label="numerical",
        )
        if ex is not None:
            ax2.plot(s, _flat(ex, s.size, "cut exact"), "-", color=_EXACT_COLOUR, lw=1.4, label="exact")
        ax2.set_xlabel(cut_label or "s")
        ax2.set_ylabel(r"$\rho$")
        ax2.set_title(f"density along {cut_label}" if cut_label else "density cut")
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize="small")
    return fig


def plot_map(path: str | os.PathLike[str], *args, **kwargs) -> None:
    """Save `map_figure(*args, **kwargs)` as a PNG at `path`."""
    save(map_figure(*args, **kwargs), path)


def plot_history(
    path: str | os.PathLike[str],
    loss: np.ndarray,
    values: Mapping[str, np.ndarray],
    ok: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Calibration history: the loss (log scale; rejected iterations marked) and the coefficients against
    the iteration."""
    fig = Figure(figsize=(10.0, 4.2))
    ax_loss, ax_par = fig.subplots(1, 2)
    it = np.arange(len(loss))
    ax_loss.semilogy(it, loss, "o-", ms=3, color=_NUMERICAL_COLOUR, label="loss")
    if ok is not None and not np.all(ok):
        bad = ~np.asarray(ok, bool)
        ax_loss.semilogy(it[bad], np.asarray(loss)[bad], "x", color=_AVERAGE_COLOUR, label="rejected (unphysical)")
    best = int(np.argmin(np.where(np.asarray(ok, bool), loss, np.inf))) if ok is not None else int(np.argmin(loss))
    ax_loss.axvline(best, color="0.6", ls=":", label=f"best (iteration {best})")
    _finish_panel(ax_loss, "loss", "iteration")
    for k, (name, v) in enumerate(values.items()):
        ax_par.plot(it, v, "o-", ms=3, color=_level_colour(k), label=name)
    _finish_panel(ax_par, "coefficient", "iteration")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save(fig, path)
