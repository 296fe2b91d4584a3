"""Speed at equal accuracy: error-against-time curves, their interpolation, and the headline figures.

A curve is one (code, configuration) on one problem: its points (resolution, steady wall time, error). The time
a curve needs for an error e is interpolated linearly in log(time) against log(error) between the two points
that bracket e, never extrapolated. Two curves are compared over the range of errors that both reach: the
ratio t_peer(e) / t_ours(e) at 5 log-spaced errors of that range; above 1 means ours is ahead.
"""

from __future__ import annotations

import math

import numpy as np

from .cases import (
    ADAPTIVE_CARTESIAN,
    CHARTS,
    ERROR_KEY,
    PAPER_BLOCK,
    PAPER_WINDOW,
    SPANNED_CARTESIAN,
    STATIC_BOX_CARTESIAN,
    UNIFORM_CARTESIAN,
)

Curve = list[tuple[int, float, float]]
"""(n, steady wall time, error), sorted by n."""


def curves(records: list[dict], chart: str) -> dict[tuple[str, str], Curve]:
    """The (code, config) curves of a chart (`CHARTS`) from the suite's records (failed or error-less runs left
    out). The runs of the paper's warm-gas configuration are timed but not drawn (another exact solution)."""
    problems = CHARTS.get(chart, (chart,))
    key = ERROR_KEY.get(chart)
    out: dict[tuple[str, str], Curve] = {}
    for r in records:
        c = r["case"]
        if c["problem"] not in problems or r.get("status") != "ok" or key is None or "p0 = 1e-3" in c["config"]:
            continue
        err = r.get("errors", {}).get(key)
        if err is None or not math.isfinite(err) or err <= 0.0:
            continue
        out.setdefault((c["code"], c["config"]), []).append((c["n"], r["wall_s"], err))
    return {k: sorted(v) for k, v in out.items()}


def time_at_error(curve: Curve, error: float) -> float | None:
    """Interpolated steady time for `error` (None outside the curve's range of errors)."""
    pts = sorted((e, t) for _, t, e in curve)
    es = np.log([p[0] for p in pts])
    ts = np.log([p[1] for p in pts])
    le = math.log(error)
    if len(pts) < 2 or le < es[0] - 1e-12 or le > es[-1] + 1e-12:
        return None
    return float(math.exp(np.interp(le, es, ts)))


def overlap(a: Curve, b: Curve) -> tuple[float, float] | None:
    """The range of errors that both curves reach, or None."""
    lo = max(min(e for *_, e in a), min(e for *_, e in b))
    hi = min(max(e for *_, e in a), max(e for *_, e in b))
    return (lo, hi) if lo <= hi else None


def compare(ours: Curve, peer: Curve, samples: int = 5) -> dict:
    """Ratios t_peer(e) / t_ours(e) over the common error range (geometric mean, min, max)."""
    rng = overlap(ours, peer)
    if rng is None:
        return {"overlap": None, "note": "the curves reach no common error"}
    errors = np.geomspace(rng[0], rng[1], samples) if rng[1] > rng[0] else np.array([rng[0]])
    ratios = []
    for e in errors:
        t_ours, t_peer = time_at_error(ours, float(e)), time_at_error(peer, float(e))
        if t_ours is not None and t_peer is not None:
            ratios.append(t_peer / t_ours)
    if not ratios:
        return {"overlap": list(rng), "note": "no interpolable common error"}
    gmean = float(math.exp(np.mean(np.log(ratios))))
    return {
        "overlap": [float(rng[0]), float(rng[1])],
        "errors": [float(e) for e in errors],
        "ratios_peer_over_ours": ratios,
        "ratio_geomean": gmean,
        "ratio_min": float(min(ratios)),
        "ratio_max": float(max(ratios)),
        "ours_ahead": gmean > 1.0,
    }


def best_config(cs: dict[tuple[str, str], Curve], code: str = "pgamr") -> str | None:
    """Our configuration that is fastest at equal error: the lowest interpolated time at the geometric middle of
    the error range common to all our curves (if there is none, the one that reaches the lowest error)."""
    ours = {cfg: c for (k, cfg), c in cs.items() if k == code and len(c) >= 2}
    if not ours:
        mine = [cfg for (k, cfg) in cs if k == code]
        return mine[0] if mine else None
    lo = max(min(e for *_, e in c) for c in ours.values())
    hi = min(max(e for *_, e in c) for c in ours.values())
    if lo > hi:
        return min(ours, key=lambda cfg: min(e for *_, e in ours[cfg]))
    mid = math.sqrt(lo * hi)
    times = {cfg: time_at_error(c, mid) for cfg, c in ours.items()}
    return min((cfg for cfg in times if times[cfg] is not None), key=lambda cfg: times[cfg])


def power_law(x: list[float], y: list[float]) -> float:
    """Fitted exponent a of y ~ x^a (least squares in log-log)."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def summarise(records: list[dict]) -> dict:
    """The headline figures: per problem the best configuration and each peer's time ratio at equal error;
    throughput and its scaling; the two-level run against the uniform fine one; compile times."""
    out: dict = {"problems": {}}
    for problem in CHARTS:
        cs = curves(records, problem)
        if not cs:
            continue
        best = best_config(cs)
        best64 = best_config({k: v for k, v in cs.items() if "f32" not in k[1]})
        entry: dict = {
            "best_pgamr_config": best,
            "best_pgamr_config_float64": best64,
            "curves": {f"{k[0]} | {k[1]}": v for k, v in cs.items()},
        }
        if best is not None:
            for (code, cfg), c in cs.items():
                if code != "pgamr":
                    entry[f"vs {code} ({cfg})"] = compare(cs[("pgamr", best)], c)
                    if best64 not in (None, best):
                        entry[f"float64 vs {code} ({cfg})"] = compare(cs[("pgamr", best64)], c)
        out["problems"][problem] = entry
    thr = [r for r in records if r["case"]["problem"] == "throughput" and r.get("status") == "ok"]
    if thr:
        t: dict = {}
        for prec in ("f64", "f32"):
            rs = sorted((r for r in thr if r["case"]["config"].endswith(prec)), key=lambda r: r["cells"])
            if not rs:
                continue
            t[prec] = {
                str(r["case"]["n"]): {
                    "cell_updates_per_s": r["cell_updates_per_s"],
                    "cpu_s": r["cpu_s"],
                    "wall_s": r["wall_s"],
                    "steps": r["steps"],
                }
                for r in rs
            }
            if len(rs) >= 3:
                per_step = [r["wall_s"] / r["steps"] for r in rs]
                t[f"{prec}_cost_exponent"] = power_law([r["cells"] for r in rs], per_step)
                cpu_step = [r["cpu_s"] / r["steps"] for r in rs if r.get("cpu_s")]
                if len(cpu_step) == len(rs):
                    t[f"{prec}_cpu_cost_exponent"] = power_law([r["cells"] for r in rs], cpu_step)
        out["throughput"] = t
    polar = {r["id"]: r for r in records if r["case"]["problem"] == "noh_polar" and r.get("status") == "ok"}
    fine = polar.get("noh_polar/pgamr/polar uniform/400")
    two = polar.get(f"noh_polar/pgamr/{PAPER_BLOCK}/400")
    if two is not None:
        paper = polar.get(f"noh_polar/pgamr/{PAPER_BLOCK}, p0 = 1e-3 (paper)/400")
        tl = {"two_level": _brief(two), "paper_p0_1e-3": _brief(paper)}
        noh_2d = curves(records, "noh_2d")
        uniform_curve = noh_2d.get(("pgamr", "polar uniform"))
        window = polar.get(f"noh_polar/pgamr/{PAPER_WINDOW}/400")
        if window is not None:
            tl["adaptive_window"] = _brief(window)
        for key, run in (("two_level", two), ("adaptive_window", window)):
            if run is None:
                continue
            if fine is not None:
                tl[f"{key}_speedup_steady"] = fine["wall_s"] / run["wall_s"]
                tl[f"{key}_speedup_including_compile"] = fine["total_first_s"] / run["total_first_s"]
                tl[f"{key}_rel_l1_over_uniform"] = run["errors"]["rel_l1_rho"] / fine["errors"]["rel_l1_rho"]
                tl[f"{key}_steady_over_uniform"] = run["wall_s"] / fine["wall_s"]
            if uniform_curve:  # the uniform polar runs as the "peer": above 1, the two-level run is faster
                t_uniform = time_at_error(uniform_curve, run["errors"]["rel_l1_rho"])
                if t_uniform is not None:
                    tl[f"{key}_uniform_time_at_its_error"] = t_uniform
                    tl[f"{key}_speedup_at_equal_error"] = t_uniform / run["wall_s"]
        if fine is not None:
            tl["uniform_fine"] = _brief(fine)
        if window is not None:
            tl["adaptive_window_compile_over_static"] = window["compile_s"] / two["compile_s"]
        if uniform_curve:
            ratio_4 = (("ratio_4", "polar two-level ratio 4"), ("window_ratio_4", "polar adaptive window ratio 4"))
            for key, label in ratio_4:
                curve = noh_2d.get(("pgamr", label))
                if curve and len(curve) >= 2:
                    tl[f"{key}_vs_uniform_at_equal_error"] = compare(curve, uniform_curve)
        out["two_level"] = tl
    cartesian = curves(records, "noh_cartesian")
    uniform = cartesian.get(("pgamr", UNIFORM_CARTESIAN))
    labels = (("adaptive_window", ADAPTIVE_CARTESIAN), ("spanned_window", SPANNED_CARTESIAN))
    for key, label in (*labels, ("static_box", STATIC_BOX_CARTESIAN)):
        two = cartesian.get(("pgamr", label))
        if two and uniform:  # above 1, the two-level runs are faster than the uniform grids at equal error
            out[f"cartesian_{key}_vs_uniform_at_equal_error"] = compare(two, uniform)
    ours = [r for r in records if r["case"]["code"] == "pgamr" and r.get("status") == "ok"]
    if ours:
        worst = max(ours, key=lambda r: r["compile_s"])
        out["compile_s"] = {
            "max": worst["compile_s"],
            "max_case": worst["id"],
            "median": float(np.median([r["compile_s"] for r in ours])),
            "over_10s": [r["id"] for r in ours if r["compile_s"] > 10.0],
            "recompile_max": max((r.get("recompile_s") or 0.0) for r in ours),
        }
    return out


def _brief(r: dict | None) -> dict | None:
    if r is None:
        return None
    keep = ("wall_s", "cpu_s", "compile_s", "total_first_s", "steps", "cells", "cell_updates_per_s")
    return {**{k: r.get(k) for k in keep}, "errors": r.get("errors")}
