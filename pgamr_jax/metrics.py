"""Verification metrics, each defined once (DESIGN.md section 4). Plain numpy on cell arrays."""

import numpy as np


def l1(num: np.ndarray, exact: np.ndarray, volume: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Volume-weighted mean |num - exact| over the cells in mask (default: all)."""
    m = np.ones(num.shape, bool) if mask is None else mask
    v = np.broadcast_to(volume, num.shape)[m]
    return float(np.sum(v * np.abs(num[m] - exact[m])) / np.sum(v))


def convergence_order(n: np.ndarray, errors: np.ndarray) -> float:
    """Fitted slope of log(error) against log(1/N) over all resolutions: the observed order of convergence."""
    return float(-np.polyfit(np.log(np.asarray(n, float)), np.log(np.asarray(errors, float)), 1)[0])


def relative_drift(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """|after - before| / max(|before|, scale), with scale the largest |before| (zero totals stay meaningful)."""
    before, after = np.asarray(before, float), np.asarray(after, float)
    scale = np.maximum(np.abs(before), np.max(np.abs(before)))
    return np.abs(after - before) / scale


def diagonal_asymmetry(rho: np.ndarray) -> float:
    """max |rho - rho^T| / max |rho| for a square 2D field: departure from symmetry about x = y."""
    return float(np.max(np.abs(rho - rho.T)) / np.max(np.abs(rho)))


def asymmetry(rho: np.ndarray, polar: bool) -> float:
    """Departure from the scene's symmetry: polar grids (axis 1 = theta) max over rings of std / mean; square
    Cartesian grids the departure from symmetry about x = y."""
    return float(np.max(np.std(rho, axis=1) / np.mean(rho, axis=1))) if polar else diagonal_asymmetry(rho)


def ring_average(r: np.ndarray, f: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Average of f over rings of the given width (cells binned by radius): (ring centres, means)."""
    r, f = np.ravel(r), np.ravel(f)
    idx = np.floor(r / width).astype(int)
    counts = np.bincount(idx)
    sums = np.bincount(idx, weights=f)
    keep = counts > 0
    return (np.nonzero(keep)[0] + 0.5) * width, sums[keep] / counts[keep]


def crossing_radius(r_ring: np.ndarray, f_ring: np.ndarray, level: float) -> float:
    """Outermost radius where the ring-averaged f falls through `level` (linear interpolation)."""
    above = np.nonzero(f_ring > level)[0]
    if above.size == 0 or above[-1] + 1 >= f_ring.size:
        return float("nan")
    i = above[-1]
    return float(r_ring[i] + (f_ring[i] - level) / (f_ring[i] - f_ring[i + 1]) * (r_ring[i + 1] - r_ring[i]))


POST_SHOCK_INNER = 0.05
"""Inner edge of the post-shock window: inside it the wall heating has its own figure (`wall_min`)."""

POST_SHOCK_GAP = 4
"""Cells between the post-shock window and the reference shock radius: the viscous front (quadratic viscosity,
c_q = 0.5) is two to three cells wide, and a front placed a cell off (the shock tolerance) must not enter it."""


def post_shock_deviation(
    r_ring: np.ndarray, f_ring: np.ndarray, reference: float, shock_radius: float, h: float
) -> float:
    """Worst relative departure of the ring-averaged f from the (uniform) post-shock reference over the rings with
    POST_SHOCK_INNER < r < shock_radius - POST_SHOCK_GAP h: max |f - reference| / reference. A mean over the
    plateau hides oscillation behind a shock (its swings cancel); the maximum sees every swing."""
    window = (r_ring > POST_SHOCK_INNER) & (r_ring < shock_radius - POST_SHOCK_GAP * h)
    if not np.any(window):
        return float("nan")
    return float(np.max(np.abs(f_ring[window] - reference)) / abs(reference))


def noh_metrics(
    r: np.ndarray,
    rho: np.ndarray,
    rho_exact: np.ndarray,
    volume: np.ndarray,
    dr: float,
    plateau_exact: float,
    pre_shock: float,
    shock_exact: float,
    owned: np.ndarray | None = None,
    rings: bool = True,
) -> dict[str, float]:
    """Noh's figures of merit (DESIGN.md section 4): relative L1 over r < 0.8, plateau (mean rho over
    0.05 < r < 0.15), wall (min rho over r < 0.05), shock radius (ring average crossing the mid density), the
    worst post-shock deviation (`post_shock_deviation` of the ring-averaged rho from the plateau, behind the
    reference shock radius `shock_exact`), and the asymmetry: for polar grids (`rings`, axis 1 =
    theta) max over rings of std / mean; for a square Cartesian grid the departure from symmetry about x = y;
    0 in 1D."""
    own = np.ones(rho.shape, bool) if owned is None else owned
    v = np.broadcast_to(volume, rho.shape)
    inner = own & (r < 0.8)
    rel_l1 = float(np.sum((v * np.abs(rho - rho_exact) / rho_exact)[inner]) / np.sum(v[inner]))
    band = own & (r > 0.05) & (r < 0.15)
    r_ring, rho_ring = ring_average(r[own], rho[own], dr)
    asym = 0.0
    if rho.ndim == 2:
        asym = asymmetry(rho, rings)
    return {
        "rel_l1_rho": rel_l1,
        "plateau": float(np.sum((v * rho)[band]) / np.sum(v[band])),
        "plateau_exact": plateau_exact,
        "wall_min": float(np.min(rho[own & (r < 0.05)])),
        "shock_radius": crossing_radius(r_ring, rho_ring, 0.5 * (plateau_exact + pre_shock)),
        "post_shock_dev": post_shock_deviation(r_ring, rho_ring, plateau_exact, shock_exact, dr),
        "asymmetry": asym,
    }


SHOCKED_MARGIN = 1.25
"""`l1_rho_shocked` is taken over r < SHOCKED_MARGIN * r_s: the shocked gas and the band ahead where a smeared or
misplaced front puts its error."""


def blast_metrics(
    r: np.ndarray,
    rho: np.ndarray,
    rho_exact: np.ndarray,
    u_r: tuple[np.ndarray, np.ndarray],
    p: tuple[np.ndarray, np.ndarray],
    volume: np.ndarray,
    dr: float,
    shock_exact: float,
    peak_exact: float,
) -> dict[str, float]:
    """A blast wave's figures of merit: L1 of rho, radial velocity and p (each a (numerical, exact) pair for u_r
    and p); L1 of rho over the shocked region and a margin ahead of it (r < 1.25 r_s, `l1_rho_shocked`: the
    grid-wide L1 shrinks with the share of the grid still at rest, so it compares runs only on one grid); the
    shock radius, where the ring-averaged rho falls most steeply outside its peak (the middle of a
    smeared front; a level crossing would move with the height of the smeared peak); the ring-averaged peak
    density (exact: the strong-shock rho2); and for a square 2D grid the departure from symmetry about x = y."""
    r_ring, rho_ring = ring_average(r, rho, dr)
    peak = int(np.argmax(rho_ring))
    drop = rho_ring[peak:-1] - rho_ring[peak + 1 :]
    front = peak + int(np.argmax(drop)) if drop.size else peak
    square = rho.ndim == 2 and rho.shape[0] == rho.shape[1]
    return {
        "l1_rho": l1(rho, rho_exact, volume),
        "l1_rho_shocked": l1(rho, rho_exact, volume, r < SHOCKED_MARGIN * shock_exact),
        "l1_u": l1(u_r[0], u_r[1], volume),
        "l1_p": l1(p[0], p[1], volume),
        "shock_radius": float(0.5 * (r_ring[front] + r_ring[min(front + 1, r_ring.size - 1)])),
        "shock_radius_exact": shock_exact,
        "peak_rho": float(rho_ring[peak]),
        "peak_rho_exact": peak_exact,
        "asymmetry": diagonal_asymmetry(rho) if square else 0.0,
    }
