"""Two-level figures (issue 4): the paper's Noh run against the uniform fine run, the interface, mass drift,
speed; Sod with a fine block; the isentropic vortex crossing a fine block (convergence order).

    python -m pgamr_jax.bench.studies.two_level [--quick]   ->   benchmarks/results/two_level-<date>.json

Timings are steady wall time (compile excluded, reported apart), measured in this one process back to back.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import metrics  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.config import load_config  # noqa: E402
from pgamr_jax.runner import run  # noqa: E402
from pgamr_jax.scenes.noh import radius_and_direction  # noqa: E402


def _timing(res) -> dict:
    return {"wall_s": res.timings.wall_s, "compile_s": res.timings.compile_s, "steps": res.steps}


def _ring_profile(res, level: int) -> tuple[np.ndarray, np.ndarray]:
    """Angle-averaged density per ring of one level (polar)."""
    geo = res.problem.levels[level].geometry
    r = np.asarray(radius_and_direction(geo.centres(0))[0])[:, 0]
    return r, np.asarray(res.states[level].rho).mean(axis=1)


def noh(quick: bool) -> dict:
    out = {}
    over = ["time.t_end=0.2"] if quick else []
    uniform = run(load_config("noh_polar", over))
    two = run(load_config("noh_paper_cold", [*over, "refinement.extent=[0.4]"]))  # the static block
    coarse = run(load_config("noh_polar", over + ["grid.n=[50]", "time.dt=0.004"]))
    out["uniform_fine"] = {**uniform.errors(), **_timing(uniform)}
    out["two_level"] = {**two.errors(), **_timing(two)}
    out["coarse_only"] = {**coarse.errors(), **_timing(coarse)}
    out["speedup_steady"] = uniform.timings.wall_s / two.timings.wall_s
    out["rel_l1_ratio_two_level_over_uniform"] = two.errors()["rel_l1_rho"] / uniform.errors()["rel_l1_rho"]

    # error by radius band: where the two-level run loses against the uniform fine one
    bands = [(0.0, 0.05), (0.05, 0.18), (0.18, 0.25), (0.25, 0.4), (0.4, 0.6), (0.6, 0.8)]
    out["rel_l1_by_band"] = {}
    for name, res in (("uniform_fine", uniform), ("two_level", two)):
        r = res.composite(lambda k, s, g: radius_and_direction(g.centres(0))[0])
        rho = res.composite(lambda k, s, g: s.rho)
        ex = res.composite(lambda k, s, g, res=res: res.exact(k)[0])
        v = res.composite(lambda k, s, g: g.volumes(0))
        total = np.sum(v[r < 0.8])
        out["rel_l1_by_band"][name] = {
            f"{a}-{b}": float(np.sum((v * np.abs(rho - ex) / ex)[(r >= a) & (r < b)]) / total) for a, b in bands
        }

    # the interface: 3 coarse cells each side, two-level against the uniform fine run (averaged over each coarse
    # ring's 8 fine rings where the coarse level owns the cells)
    r_u, rho_u = _ring_profile(uniform, 0)
    two_lv = two.problem.solver
    hc = two_lv.coarse.geometry.dr
    owned_c = np.asarray(two_lv.coarse_owned)[:, 0]
    r_iface = float(np.argmax(owned_c)) * hc  # first coarse ring the coarse level owns: its inner face
    r_c, rho_c = _ring_profile(two, 0)
    r_f, rho_f = _ring_profile(two, 1)
    ratio = two_lv.axes[0].ratio
    rho_u_coarse = rho_u.reshape(-1, ratio).mean(axis=1)  # uniform fine averaged over coarse rings
    band_c = owned_c & (r_c < r_iface + 3 * hc)
    owned_f = np.asarray(two_lv.fine_owned)[:, 0]
    band_f = owned_f & (r_f > r_iface - 3 * hc)
    diffs = np.concatenate(
        [
            np.abs(rho_c[band_c] - rho_u_coarse[band_c]) / rho_u_coarse[band_c],
            np.abs(rho_f[band_f] - rho_u[: rho_f.size][band_f]) / rho_u[: rho_f.size][band_f],
        ]
    )
    outside = owned_c & (r_c < 0.95)
    beyond = outside & (r_c > r_iface + 3 * hc)  # past the band: a wave sent out by the interface would show here
    coarse_rho = _ring_profile(coarse, 0)[1]
    out["interface"] = {
        "max_rel_diff_beyond_band_vs_uniform": float(
            np.max(np.abs(rho_c[beyond] - rho_u_coarse[beyond]) / rho_u_coarse[beyond])
        ),
        "max_rel_diff_beyond_band_coarse_only_vs_uniform": float(
            np.max(np.abs(coarse_rho[beyond] - rho_u_coarse[beyond]) / rho_u_coarse[beyond])
        ),
        "r_interface": r_iface,
        "max_rel_diff_band_3_coarse_cells": float(diffs.max()),
        "max_rel_diff_coarse_region_vs_uniform": float(
            np.max(np.abs(rho_c[outside] - rho_u_coarse[outside]) / rho_u_coarse[outside])
        ),
        "max_rel_diff_coarse_only_run_vs_uniform": float(
            np.max(np.abs(_ring_profile(coarse, 0)[1][outside] - rho_u_coarse[outside]) / rho_u_coarse[outside])
        ),
    }

    # mass against the inflow budget pi (1 + t)^2 (cylindrical Noh, u0 = rho0 = r_max = 1)
    t = two.time
    budget = np.pi * (1.0 + t) ** 2
    for name, res in (("uniform_fine", uniform), ("two_level", two), ("coarse_only", coarse)):
        mass = float(np.sum(res.composite(lambda k, s, g: s.rho * g.volumes(0))))
        out[name]["mass_rel_drift_vs_budget"] = abs(mass - budget) / budget

    warm = run(load_config("noh_paper", over))
    out["noh_paper_p0_1e-3"] = {
        **warm.errors(),
        **_timing(warm),
        "reference": "p0 = 1e-3 Rankine-Hugoniot on the isentropically compressed inflow: plateau 15.78, shock 0.2019",
    }
    return out


def sod() -> dict:
    out = {}
    uniform = run(load_config("sod", ["grid.n=[400]"]))
    out["uniform_400"] = {**uniform.errors(), **_timing(uniform)}
    for name, ext in (("block_all_waves", [0.2, 0.95]), ("block_shock_contact", [0.4, 0.95])):
        res = run(load_config("sod", ["grid.n=[100]", "refinement.ratio=4", f"refinement.extent={ext}"]))
        out[name] = {**res.errors(), **_timing(res), "extent": ext}
        out[name]["l1_ratio_vs_uniform"] = res.errors()["l1_rho"] / uniform.errors()["l1_rho"]
    return out


def vortex(quick: bool) -> dict:
    ns = [32, 64] if quick else [32, 64, 128]
    errs = []
    for n in ns:
        res = run(
            load_config(
                "isentropic_vortex",
                [f"grid.n=[{n}, {n}]", "refinement.ratio=2", "refinement.extent=[-2.5, 2.5, -2.5, 2.5]"],
            )
        )
        errs.append(res.errors()["l1_rho"])
    return {"n_coarse": ns, "l1_rho": errs, "order": metrics.convergence_order(np.asarray(ns), np.asarray(errs))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=("sod", "vortex", "noh"), default=None, help="one part only")
    args = ap.parse_args()
    res = {
        "date": datetime.date.today().isoformat(),
        "machine": platform.node(),
        "processor": platform.processor() or platform.machine(),
        "device": jax.devices()[0].device_kind,
        "quick": args.quick,
    }
    parts = {"sod": sod, "vortex": lambda: vortex(args.quick), "noh": lambda: noh(args.quick)}
    for name, fn in parts.items():
        if args.only in (None, name):
            res[name] = fn()
    RESULTS.mkdir(exist_ok=True)
    tag = ("-quick" if args.quick else "") + (f"-{args.only}" if args.only else "")
    path = RESULTS / f"two_level-{res['date']}{tag}.json"
    path.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
