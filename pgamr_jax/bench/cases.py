"""The fixed benchmark matrix: which problem, code, configuration and resolution each case runs.

A case is plain data (JSON-able), so that the suite can hand it to a fresh process. Resolutions follow each
preset's own ratio of time step to cell size (a fixed-dt preset keeps dt / h; a cfl preset keeps its cfl), so
the error of every point belongs to the same scheme; t_end is never changed, so every error is the error of the
problem as defined. `--quick` keeps the smallest resolutions of every curve (sized for 5 minutes on 2 CPU cores);
the full matrix drops what would not fit an hour there (see `FULL_CUTS`; docs/benchmarks.md gives the suite's times).
"""

from __future__ import annotations

import dataclasses

PROBLEMS = (
    "sod",
    "noh_cartesian",
    "noh_polar",
    "noh_radial",
    "sedov_spherical",
    "sedov_2d",
    "isentropic_vortex",
    "throughput",
)
"""Problems in the order they run and are reported."""

CHARTS = {
    "sod": ("sod",),
    "noh_2d": ("noh_cartesian", "noh_polar"),
    "noh_radial": ("noh_radial",),
    "sedov_spherical": ("sedov_spherical",),
    "sedov_2d": ("sedov_2d",),
    "isentropic_vortex": ("isentropic_vortex",),
    "noh_polar_two_level": ("noh_polar",),
}
"""Error-against-time charts: 2D Noh gathers our Cartesian and polar runs (the same problem, exact solution and
metric on both grids) with the peers' Cartesian runs; the polar two-level chart draws the uniform polar grids
against the static block and the adaptive window."""

ERROR_KEY = {
    "sod": "l1_rho",
    "noh_cartesian": "rel_l1_rho",
    "noh_polar": "rel_l1_rho",
    "noh_radial": "rel_l1_rho",
    "sedov_spherical": "l1_rho",
    "sedov_2d": "l1_rho_shocked",
    "isentropic_vortex": "l1_rho",
    "noh_2d": "rel_l1_rho",
    "noh_polar_two_level": "rel_l1_rho",
}
"""The error on each problem's chart (DESIGN.md section 4: L1 of density; Noh: relative L1 over r < 0.8)."""

FULL_CUTS = (
    "noh_cartesian 800^2: about 5200 steps of 640^2 cells at cfl 0.4 (3.4e9 cell updates), over an hour here",
    "noh_cartesian 400^2 for the peers, and ours at dt = 0.1 h: minutes each (pyro 200^2 took 44 s before)",
    "sod N >= 1600 for pyro (numpy on an N x 4 strip, its time grows as N^2)",
    "noh_polar two-level and uniform 400, our noh_cartesian 200^2 and 400^2, run once each (no repeats): each takes"
    " half a minute to four minutes; our compile is timed apart from that run's steady time",
    "noh_polar two-level with the paper's block at fine 1/200: its coarse 1/25 level's error in the inflow dominates",
    "throughput float32 at 512^2 only (float64 over 128^2 .. 2048^2)",
    "sedov_spherical N = 800: the hot first cell's sound speed sets dt early on, so the step count grows faster than N",
)
"""What the full matrix leaves out so that it fits an hour on 2 shared CPU cores (docs/benchmarks.md says so too)."""


PAPER_BLOCK = "polar two-level ratio 8 (the paper's)"
"""Configuration label of the paper's two-level run with its static block (coarse 1/50, fine 1/400, R_f = 0.4)."""

UNIFORM_CARTESIAN = "rk2 mp4_positive_hat cfl 0.4"
"""Configuration label of the quarter-domain Cartesian Noh on uniform grids at cfl 0.4 (the preset's numerics)."""

ADAPTIVE_CARTESIAN = f"{UNIFORM_CARTESIAN}, adaptive window 0.3 ratio 2"
"""Configuration label of the quarter-domain Cartesian Noh with an adaptive band 0.3 wide (n: fine cells per axis)."""

SPANNED_CARTESIAN = f"{UNIFORM_CARTESIAN}, adaptive window 0.3 over y < 0.3 ratio 2"
"""Configuration label of the quarter-domain Cartesian Noh with the window 0.3 wide along x over the static span
y < 0.3 (`refinement.across`), around the quarter circle of the shock (n: fine cells per axis of the domain)."""

STATIC_BOX_CARTESIAN = f"{UNIFORM_CARTESIAN}, static box [0, 0.3]^2 ratio 2"
"""Configuration label of the quarter-domain Cartesian Noh with a static fine box around the origin's quarter circle
(n: fine cells per axis of the whole domain)."""

UNIFORM_SEDOV_2D = "rk2 mp4_limited_mapped cfl 0.8"
"""Configuration label of the quarter-domain 2D blast on uniform grids (the preset's numerics)."""

STATIC_BOX_SEDOV_2D = f"{UNIFORM_SEDOV_2D}, static box [0, 0.84]^2 ratio 2"
"""Configuration label of the 2D blast with a static fine box that holds the shock until t = 0.6 or so, after which
the shock is the coarse level's (n: fine cells per axis of the whole domain)."""

PAPER_WINDOW = "polar adaptive window ratio 8 (noh_paper_cold)"
"""Configuration label of the paper's run with the adaptive window 0.3 wide (coarse 1/50, fine 1/400)."""


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of one code on one problem at one resolution."""

    problem: str
    code: str
    """"pgamr" or a peer: "pyro", "jf1uids", "astronomix"."""
    config: str
    """Configuration label: one chart line per (code, config)."""
    n: int
    """Cells per axis (the radial count on polar grids)."""
    preset: str = ""
    """pgamr preset (configs/<preset>.toml); also names the reference problem for the peers' errors."""
    overrides: tuple[str, ...] = ()
    """--set KEY=VALUE strings for pgamr (the peers read the grid and times from them too)."""
    x64: bool = True
    repeats: int = 2
    """Steady runs after the first (which compiles and warms up); the best is reported."""
    timeout_s: float = 600.0
    box: float = 1.0
    """Peers without a prescribed-inflow boundary run on [0, box]^d at the same cell size, scored on [0, 1]^d."""

    @property
    def id(self) -> str:
        return f"{self.problem}/{self.code}/{self.config}/{self.n}"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict) -> Case:
        return Case(**{**d, "overrides": tuple(d.get("overrides", ()))})


def _prec(x64: bool) -> str:
    return "f64" if x64 else "f32"


def sod(quick: bool) -> list[Case]:
    ns = (100, 200, 400, 800) if quick else (100, 200, 400, 800, 1600, 3200)
    out = []
    for rk in ("rk2", "rk4"):
        for x64 in (True, False):
            if quick and not (x64 or rk == "rk2"):
                continue
            for n in ns if not quick else (ns if (x64 and rk == "rk2") else ns[2:3]):
                over = (f"grid.n=[{n}]", f"numerics.rk={rk}")
                out.append(Case("sod", "pgamr", f"{rk} {_prec(x64)}", n, "sod", over, x64, repeats=3))
    for n in ns[:3] if quick else ns:  # the positivity-preserving option with local bounds: more accurate per cell
        over = (f"grid.n=[{n}]", "numerics.limiter=bounded")
        out.append(Case("sod", "pgamr", "rk2 mp4_limited f64", n, "sod", over, True, repeats=3))
    for n in (100, 200) if quick else (100, 200, 400, 800):
        out.append(Case("sod", "pyro", "CTU HLLC", n, "sod", (f"grid.n=[{n}]",), repeats=1 if n <= 200 else 0))
    for code in ("jf1uids", "astronomix"):
        for n in ns[:3] if quick else ns:
            out.append(Case("sod", code, "RK2 minmod HLLC f64", n, "sod", (f"grid.n=[{n}]",), repeats=3))
    return out


def noh_cartesian(quick: bool) -> list[Case]:
    """Ours at cfl 0.4, at the preset's dt = 0.1 h (5e-4 at 200^2), with an adaptive window 0.3 wide in x (a band
    over all of y, and over the span y < 0.3) and with a static box [0, 0.3]^2, all at ratio 2 and labelled by their
    fine cells per axis; the peers at their own CFL numbers."""
    ns = (50, 100) if quick else (50, 100, 200, 400)
    small = ns[:3]

    def reps(n: int) -> int:  # a 400^2 run takes minutes: its first (compiling) run is its only one
        return 2 if n <= 100 else (1 if n <= 200 else 0)

    def our_reps(n: int) -> int:  # our compile is timed apart from the first run's steady time; a peer's is not
        return 2 if n <= 100 else 0

    out = []
    for n in ns:
        over = (f"grid.n=[{n}, {n}]", "time.cfl=0.4")
        out.append(Case("noh_cartesian", "pgamr", UNIFORM_CARTESIAN, n, "noh_cartesian", over, repeats=our_reps(n)))
    if not quick:
        for n in (200, 400):  # coarse n / 2: a window 0.3 wide needs 30 coarse cells for zone 2 and the restriction
            coarse = (f"grid.n=[{n // 2}, {n // 2}]", "time.cfl=0.4", "refinement.ratio=2")
            for label, where in (
                (ADAPTIVE_CARTESIAN, ("refinement.window=0.3",)),
                (SPANNED_CARTESIAN, ("refinement.window=0.3", "refinement.across=[0.0, 0.3]")),
                (STATIC_BOX_CARTESIAN, ("refinement.extent=[0.0, 0.3, 0.0, 0.3]",)),
            ):
                out.append(Case("noh_cartesian", "pgamr", label, n, "noh_cartesian", (*coarse, *where), repeats=0))
        for n in small:
            over = (f"grid.n=[{n}, {n}]", f"time.dt={0.1 / n!r}")
            out.append(
                Case(
                    "noh_cartesian",
                    "pgamr",
                    "rk2 mp4_positive_hat dt 0.1 h",
                    n,
                    "noh_cartesian",
                    over,
                    repeats=our_reps(n),
                )
            )
    for n in small:
        over = (f"grid.n=[{n}, {n}]",)
        out.append(
            Case("noh_cartesian", "pyro", "CTU HLLC", n, "noh_cartesian", over, repeats=0 if quick or n > 100 else 1)
        )
        for code in ("jf1uids", "astronomix"):
            for label, box in (("open edges", 1.0), ("box 1.6", 1.6)):
                if quick and box == 1.0 and n > 50:
                    continue
                cfg = f"RK2 minmod HLLC f64, {label}"
                out.append(Case("noh_cartesian", code, cfg, n, "noh_cartesian", over, repeats=reps(n), box=box))
    return out


def noh_polar(quick: bool) -> list[Case]:
    """Uniform polar grids (dt = 0.2 dr, as the presets) and two-level runs, cold gas: the paper's (coarse 1/50,
    ratio 8) with its static block R_f = 0.4 and with the adaptive window 0.3 wide (the preset noh_paper_cold), and
    ratio 4 (coarse 1/50 and 1/100: fine 1/200 with R_f = 0.5 and 1/400 with R_f = 0.4, and both with the window),
    which are the two-level curves of the chart; the paper's own run (p0 = 1e-3, static block) is timed too. The
    paper's block at fine 1/200 (coarse 1/25) is not run: its coarse level's error in the inflow sets its own far
    above the other runs' (docs/design-decisions.md, "The fine level's repair split at the ghosts' front")."""
    ns = (50, 100) if quick else (50, 100, 200, 400)
    out = []
    for n in ns:
        over = (f"grid.n=[{n}]", f"time.dt={0.2 / n!r}")
        out.append(Case("noh_polar", "pgamr", "polar uniform", n, "noh_polar", over, repeats=1 if n <= 200 else 0))
    if not quick:
        for n, r_f in ((200, 0.5), (400, 0.4)):  # the fine 1/200 block is wider: zone 2 is a fixed count of its cells
            coarse = (f"grid.n=[{n // 4}]", "refinement.ratio=4", f"time.dt={0.8 / n!r}")
            block = (*coarse, f"refinement.extent=[{r_f}]")
            out.append(Case("noh_polar", "pgamr", "polar two-level ratio 4", n, "noh_paper_cold", block, repeats=1))
            window = (*coarse, "refinement.window=0.3")
            out.append(Case("noh_polar", "pgamr", "polar adaptive window ratio 4", n, "noh_paper_cold", window, 1))
        static = ("refinement.extent=[0.4]",)
        out.append(Case("noh_polar", "pgamr", PAPER_BLOCK, 400, "noh_paper_cold", static, repeats=1, timeout_s=900))
        out.append(Case("noh_polar", "pgamr", PAPER_WINDOW, 400, "noh_paper_cold", (), repeats=1, timeout_s=900))
        out.append(Case("noh_polar", "pgamr", PAPER_BLOCK + ", p0 = 1e-3 (paper)", 400, "noh_paper", (), repeats=0))
    return out


def noh_radial(quick: bool) -> list[Case]:
    ns = (100,) if quick else (100, 200, 400, 800, 1600)
    return [
        Case("noh_radial", "pgamr", "rk2 f64", n, "noh_radial", (f"grid.n=[{n}]", f"time.dt={0.2 / n!r}"), repeats=2)
        for n in ns
    ]


def sedov_spherical(quick: bool) -> list[Case]:
    """The spherical blast (radial1d, k = 3, the preset's cfl 0.4 and limited kernel) and astronomix's 1D spherical
    finite-volume scheme on the same cells; jf1uids is not run (astronomix is its continuation)."""
    ns = (100, 200) if quick else (100, 200, 400)
    out = []
    for n in ns:
        over = (f"grid.n=[{n}]",)
        reps = 2 if n <= 100 else (0 if quick or n > 200 else 1)
        out.append(
            Case("sedov_spherical", "pgamr", "rk2 mp4_limited_mapped f64", n, "sedov_spherical", over, repeats=reps)
        )
        out.append(
            Case("sedov_spherical", "astronomix", "MUSCL-Hancock minmod HLL f64", n, "sedov_spherical", over, repeats=2)
        )
    return out


def sedov_2d(quick: bool) -> list[Case]:
    """The quarter-domain blast (the preset: cfl 0.8, `bounded_mapped`) on uniform grids and with a static fine box
    at ratio 2 (coarse n / 2). No window: the band of `refinement.window` follows a front along one axis, and a
    blast's front spans both; a box must hold its whole expansion. Scored by L1(rho) over r < 1.25 r_s."""
    ns = (50,) if quick else (50, 100, 200)
    out = [
        Case(
            "sedov_2d",
            "pgamr",
            UNIFORM_SEDOV_2D,
            n,
            "sedov_2d",
            (f"grid.n=[{n}, {n}]",),
            repeats=0 if n > 100 else 1,
            timeout_s=900.0,
        )
        for n in ns
    ]
    if not quick:
        for n in (100, 200):
            over = (f"grid.n=[{n // 2}, {n // 2}]", "refinement.ratio=2", "refinement.extent=[0.0, 0.84, 0.0, 0.84]")
            out.append(Case("sedov_2d", "pgamr", STATIC_BOX_SEDOV_2D, n, "sedov_2d", over, repeats=0, timeout_s=900.0))
    return out


def isentropic_vortex(quick: bool) -> list[Case]:
    ns = (32,) if quick else (32, 64, 128, 256)
    return [
        Case("isentropic_vortex", "pgamr", "rk2 f64", n, "isentropic_vortex", (f"grid.n=[{n}, {n}]",), repeats=2)
        for n in ns
    ]


def throughput(quick: bool) -> list[Case]:
    """cartesian2d, float64, RK2, plain M'4 (the isentropic vortex, periodic): a fixed number of small steps.

    The best of 4 repeats at every size (the same at every size, so the fitted cost exponent is not biased): with
    fewer repeats the throughput of the large sizes scattered from one full run to the next on a shared machine
    (docs/design-decisions.md, "Benchmark repeats: the best of several, the same count at every size")."""
    ns = (128, 512) if quick else (128, 256, 512, 1024, 2048)
    out = []
    for x64 in (True, False):
        for n in ns if x64 else (512,):
            steps = max(4, min(40, int(40 * (256 / n) ** 2)))
            over = (f"grid.n=[{n}, {n}]", "time.dt=0.0001", f"time.t_end={steps * 1e-4!r}")
            out.append(Case("throughput", "pgamr", f"rk2 mp4 {_prec(x64)}", n, "isentropic_vortex", over, x64, 4))
    return out


def matrix(quick: bool, only: tuple[str, ...] = (), peers: bool = True) -> list[Case]:
    """Every case of the (quick or full) matrix, problems in `PROBLEMS` order; `only` keeps some problems."""
    builders = {
        "sod": sod,
        "noh_cartesian": noh_cartesian,
        "noh_polar": noh_polar,
        "noh_radial": noh_radial,
        "sedov_spherical": sedov_spherical,
        "sedov_2d": sedov_2d,
        "isentropic_vortex": isentropic_vortex,
        "throughput": throughput,
    }
    cases = []
    for name in PROBLEMS:
        if only and name not in only:
            continue
        cases.extend(c for c in builders[name](quick) if peers or c.code == "pgamr")
    return cases
