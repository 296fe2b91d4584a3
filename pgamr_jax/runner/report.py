"""What a run leaves behind: summary.json, the figures, final.h5 (or last_good.h5) and the list of files."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import jax
import numpy as np
from matplotlib.figure import Figure

from .. import io, plots

if TYPE_CHECKING:  # annotation only: Result calls these
    from .result import Result


def summary(result: Result) -> dict:
    """The summary.json contract."""
    p = result.problem
    return {
        "scene": p.cfg.scene.name,
        "geometry": p.geometry.name,
        "levels": len(p.levels),
        "cells": int(sum(np.prod(lv.geometry.shape) for lv in p.levels)),
        "cells_per_level": [int(np.prod(lv.geometry.shape)) for lv in p.levels],
        "steps": result.steps,
        "t_end": result.time,
        "t_end_requested": p.cfg.time.t_end,
        "wall_s": result.timings.wall_s,
        "compile_s": result.timings.compile_s,
        "cell_updates_per_s": result.cell_updates_per_s(),
        "precision": "float64" if p.cfg.precision.x64 else "float32",
        "device": jax.devices()[0].device_kind,
        "devices": p.cfg.devices,
        "max_displacement_cells": float(result.carry.max_displacement),
        "retried_steps": int(result.carry.retried_steps),
        "retries": int(result.carry.retries),
        "heat_flux_capped_steps": [int(n) for n in result.carry.heat_flux_capped_steps],
        "errors": result.errors() if result.failure is None else {},
        "status": "ok" if result.failure is None else "failed",
        "failure": result.failure,
    }


def write_outputs(result: Result, out_dir: str | os.PathLike) -> list[Path]:
    """final.h5 (or last_good.h5 after a failure), summary.json and PNG figures; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    h5 = out / ("final.h5" if result.failure is None else "last_good.h5")
    io.write_snapshot(h5, result.snapshot())
    written.append(h5)
    js = out / "summary.json"
    tmp = js.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary(result), indent=2) + "\n")
    os.replace(tmp, js)
    written.append(js)
    for name, fig in figures(result).items():
        plots.save(fig, out / name)
        written.append(out / name)
    return written


def _specific_energy(p, rho, gamma):
    """Exact e for the figures; left out (NaN) where the exact density vanishes (the Sedov centre, e -> inf)."""
    tiny = rho < 1e-6 * np.max(rho)
    return np.where(tiny, np.nan, p / ((gamma - 1.0) * np.where(tiny, 1.0, rho)))


def figures(result: Result) -> dict[str, Figure]:
    """The run's figures by file name: profiles.png (1D; 2D Noh and Sedov: every cell against r, coloured by
    level, with the interface) and density maps (2D)."""
    p = result.problem
    gamma = p.cfg.physics.gamma
    data = result.level_data()
    n_levels = len(data)
    geometries, owned = result.placement
    cells = "+".join("x".join(map(str, lv.geometry.shape)) for lv in p.levels)
    title = f"{p.cfg.scene.name}, t = {result.time:.4g}, {cells} cells"
    exact_levels = [result.exact(k) for k in range(n_levels)]
    has_exact = exact_levels[0] is not None
    sizes = [int(np.count_nonzero(o)) for o in owned]
    masks = [np.repeat(np.arange(n_levels) == k, sizes) for k in range(n_levels)] if n_levels > 1 else None

    def composite(get):
        return np.concatenate([np.asarray(get(k, d))[o] for k, (d, o) in enumerate(zip(data, owned, strict=True))])

    def exact_fields(u_of):
        if not has_exact:
            return None
        rho = composite(lambda k, d: exact_levels[k][0])
        pe = composite(lambda k, d: exact_levels[k][2])
        u = composite(lambda k, d: u_of(d, np.asarray(exact_levels[k][1])))
        return {"rho": rho, "u": u, "p": pe, "e": _specific_energy(pe, rho, gamma)}

    written: dict[str, Figure] = {}
    geo = p.geometry
    if geo.ndim == 1:
        key = "r" if "r" in data[0].coords else "x"
        xs = composite(lambda k, d: d.coords[key])
        fields = {q: composite(lambda k, d, q=q: getattr(d, q)) for q in ("rho", "p", "e")}
        fields["u"] = composite(lambda k, d: d.u[..., 0])
        return {
            "profiles.png": plots.profiles_figure(
                xs,
                fields,
                exact=exact_fields(lambda d, u: u[0]),
                title=title,
                xlabel=key,
                markers_by_level=masks,
                interfaces=_interfaces(xs, masks),
            )
        }
    if p.scene.radially_symmetric:  # every cell against r
        r = composite(lambda k, d: np.hypot(d.coords["x"], d.coords["y"]))

        def radial(d, u):  # u: (..., 2) Cartesian components, trailing
            xy = np.stack([d.coords["x"], d.coords["y"]], axis=-1)
            return np.sum(u * xy, axis=-1) / np.maximum(np.hypot(d.coords["x"], d.coords["y"]), 1e-300)

        fields = {"rho": composite(lambda k, d: d.rho), "u": composite(lambda k, d: radial(d, d.u))}
        fields["p"] = composite(lambda k, d: d.p)
        fields["e"] = composite(lambda k, d: d.e)
        edges = _interfaces(r, masks) if geo.block_is_disc else []  # a disc block or a window: radii
        written["profiles.png"] = plots.scatter_radial_figure(
            r,
            fields,
            exact=exact_fields(lambda d, u: radial(d, np.moveaxis(u, 0, -1))),
            title=title,
            level_masks=masks,
            interfaces=edges,
        )
    for k, d in enumerate(data):
        lv_geo = geometries[k]
        ex = exact_levels[k]
        x, y = d.coords["x"], d.coords["y"]
        j, s_cut, cut_label = lv_geo.map_cut(x, y)
        cut = (s_cut, d.rho[:, j], None if ex is None else ex[0][:, j])
        written["density.png" if k == 0 else f"density_level{k}.png"] = plots.map_figure(
            x,
            y,
            d.rho,
            title=f"{title}, level {k}" if n_levels > 1 else title,
            cut=cut,
            cut_label=cut_label,
        )
    return written


def _interfaces(x: np.ndarray, masks: list[np.ndarray] | None) -> list[float]:
    """Positions between the points of different levels (sorted by x): the fine/coarse interfaces."""
    if masks is None:
        return []
    level = np.argmax(np.stack(masks), axis=0)
    order = np.argsort(x, kind="stable")
    xs, lv = x[order], level[order]
    change = np.nonzero(lv[1:] != lv[:-1])[0]
    return [float(0.5 * (xs[i] + xs[i + 1])) for i in change]
