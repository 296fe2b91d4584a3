"""Charts of a benchmark run (PNG, log-log): error against steady wall time per problem, one line per code and
configuration with each point labelled by its resolution; cell updates per second against problem size."""

from __future__ import annotations

from pathlib import Path

from matplotlib import colormaps
from matplotlib.figure import Figure

from .cases import CHARTS, ERROR_KEY
from .pareto import curves

STYLE = {"pgamr": "-", "pyro": "--", "jf1uids": ":", "astronomix": "-."}

TITLES = {
    "noh_polar_two_level": "cylindrical Noh, polar: uniform grids, static block, adaptive window (points: fine cells)"
}
"""Chart titles other than the default "<chart>: error against time"."""


def pareto_chart(records: list[dict], problem: str, path: Path, title: str = "") -> Path | None:
    """Error against steady wall time for every (code, configuration) of one problem."""
    cs = curves(records, problem)
    if not cs:
        return None
    fig = Figure(figsize=(7.5, 5.2))
    ax = fig.add_subplot()
    palette = colormaps["tab20"].colors if len(cs) > 10 else None  # past ten lines the default cycle repeats
    for k, ((code, cfg), pts) in enumerate(sorted(cs.items())):
        t = [p[1] for p in pts]
        e = [p[2] for p in pts]
        color = None if palette is None else palette[k % len(palette)]
        (line,) = ax.loglog(t, e, STYLE.get(code, "-"), marker="o", ms=4, color=color, label=f"{code}: {cfg}")
        for n, ti, ei in pts:
            ax.annotate(str(n), (ti, ei), textcoords="offset points", xytext=(4, 3), fontsize=7, color=line.get_color())
    ax.set_xlabel("steady wall time (s)")
    ax.set_ylabel(ERROR_KEY[problem].replace("_", " "))
    ax.set_title(title or f"{problem}: error against time (points: cells per axis)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def throughput_chart(records: list[dict], path: Path, title: str = "") -> Path | None:
    """Cell updates per second (steady) against the number of cells, one line per problem, code and config."""
    lines: dict[tuple[str, str, str], list[tuple[int, float]]] = {}
    for r in records:
        if r.get("status") != "ok" or not r.get("cell_updates_per_s"):
            continue
        c = r["case"]
        lines.setdefault((c["problem"], c["code"], c["config"]), []).append((r["cells"], r["cell_updates_per_s"]))
    if not lines:
        return None
    fig = Figure(figsize=(7.5, 5.2))
    ax = fig.add_subplot()
    for (problem, code, cfg), pts in sorted(lines.items()):
        pts.sort()
        ax.loglog(
            [p[0] for p in pts],
            [p[1] for p in pts],
            STYLE.get(code, "-"),
            marker="o",
            ms=3,
            label=f"{problem} | {code}: {cfg}",
        )
    ax.set_xlabel("cells")
    ax.set_ylabel("cell updates per second (steady)")
    ax.set_title(title or "throughput against problem size")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def write_charts(records: list[dict], out_dir: Path, tag: str) -> list[Path]:
    """One Pareto chart per problem with errors, and the throughput chart; returns the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for problem in CHARTS:
        p = pareto_chart(records, problem, out_dir / f"bench-{problem}-{tag}.png", TITLES.get(problem, ""))
        if p is not None:
            written.append(p)
    p = throughput_chart(records, out_dir / f"bench-throughput-{tag}.png")
    if p is not None:
        written.append(p)
    return written


def fine_share_chart(rows: list[dict], path: Path, shock_speed: float | None = None) -> Path:
    """The fine level over time, one line per adaptive run (`studies.adaptive_window.history` rows): its share of
    the domain's area and of the uniform fine grid's cells (left), and the range of axis 0 it owns, with the
    shock's radius `shock_speed` t when given (right)."""
    fig = Figure(figsize=(10, 4.2))
    share, where = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for k, row in enumerate(rows):
        color = f"C{k}"
        s = [p for p in row["series"] if p["owns_axis0"] is not None]
        t = [p["t"] for p in s]
        share.plot(t, [p["area_fraction"] for p in s], "-", color=color, label=f"{row['preset']}: area")
        share.plot(t, [p["cell_fraction"] for p in s], "--", color=color, label=f"{row['preset']}: cells")
        lo, hi = [p["owns_axis0"][0] for p in s], [p["owns_axis0"][1] for p in s]
        where.fill_between(t, lo, hi, color=color, alpha=0.3, step="post", label=f"{row['preset']}: {row['run']}")
    if shock_speed is not None:
        t_end = max(p["t"] for row in rows for p in row["series"])
        where.plot([0.0, t_end], [0.0, shock_speed * t_end], "k:", label="shock radius t / 3")
    share.set_xlabel("t")
    share.set_ylabel("fraction of the domain that is fine")
    share.set_title("fine share (area; cells of the uniform fine grid)")
    share.grid(True, alpha=0.3)
    share.legend(fontsize=7)
    where.set_xlabel("t")
    where.set_ylabel("r or x owned by the fine level")
    where.set_title("where the fine level is")
    where.grid(True, alpha=0.3)
    where.set_ylim(0.0, 1.4 * max(p["owns_axis0"][1] for row in rows for p in row["series"] if p["owns_axis0"]))
    where.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
