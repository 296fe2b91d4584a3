"""Positivity-preserving remeshing: a sharp kernel's remesh as a positive base remesh plus limited face fluxes.

The sharp kernel (M'4) has negative weights, so remeshing (m, m u, m E) can make rho e negative at strong shocks. A
base kernel with weights >= 0 (the cubic B-spline, or the hat) keeps every remeshed state admissible, by the
super-additivity of rho e(rho, m, E). The B-spline smooths even particles that have not moved: robust at strong
shocks, but where cell volumes vary (the polar origin, spherical centre) a state at rest drifts; the hat is the
identity at rest on any grid but too weak alone for the strongest rarefactions and shocks (123, Toro 3-4). Both
kernels are partitions of unity, so the sharp kernel minus the base, per particle, has zero sum over the shifts of
each axis and is a difference of face fluxes:
    remesh_sharp(q) = remesh_base(q) - sum_a D_a(Phi_a),   D_a(Phi)_j = Phi_{j+1/2} - Phi_{j-1/2}.
Flux-corrected transport (Boris-Book, Zalesak): scale each face flux by C in [0, 1]. Any C keeps the result
exactly conservative and keeps uniform states uniform (Phi = 0 there). C is chosen per face so that the two
"bar states" U^low_j -/+ N C Phi (N = 2 x dimension) keep density and rho e above a fraction eps of the
low-order state; the node state is their convex combination, so it is admissible too (concavity of rho e). In
smooth flow C = 1 and the result is the sharp kernel's remesh to round-off. In 2D the flux of axis a uses the
mean of the two kernels' weights on the other axis, which makes the decomposition exact and symmetric under
x <-> y. Nothing here is particular to M'4: the fluxes live on the sharp kernel's stencil, which must contain the
base's (`PositiveRemesher` checks it).

Where the limiter acts (C < 1) the low-order state shows through, and on mapped grids the B-spline's smoothing
of masses is not a smoothing of densities: with the local bounds, a uniform gas at rest on radial1d drifts
strongly in the first cells, and mass comes in through the outer edge. A third positive base avoids both: the
hat remesh followed by a positive exchange between neighbouring nodes, each sending the fraction
c min(V_j, V_j+1) / V_j of its state (c at most EXCHANGE = 1/6, the B-spline's weight of a neighbour at rest, and
at most EXCHANGE_PER_CELL_MOVED times the particles' displacement in cells, so that it diffuses like an upwind
flux and not by a fixed fraction per remesh). Its net flux c min(V) (U_j / V_j - U_j+1 / V_j+1) diffuses the
conserved densities, so it vanishes for a uniform state on any grid; it is a flux, so
sharp = base - sum_a D_a(Phi_a - X_a) keeps the flux-corrected form. The local bounds compare densities when the
cell volumes are given, and count the particles at their own volumes after the update.

The module is longer than most because the face fluxes, their gather-form derivatives (`shifted_sum`, see
plain.py), the exchange and the bounds are one limited remesh, built and checked together.
"""

from __future__ import annotations

import functools
import itertools

import equinox as eqx
import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero
from jaxtyping import Array, Float

from ..operators import component_sum
from .kernels import AbstractKernel, CubicBSpline, MPrime4
from .linear import linear_call
from .plain import AbstractRemesher, computed_apart, pad_grid, remesh, shift, symmetric_sum, window
from .repair import DONOR_RADIUS, REPAIR_RADIUS, repair_particles

EPS = 0.01
"""Bar states keep at least this fraction of the low-order (hat) state's density and internal energy."""

BOUND_TOLERANCE = 1e-10
"""Relative size (of the cell's low-order mass) below which a density push and a cell's room to its local bound
count as zero, or BOUND_TOLERANCE_EPS machine epsilons where that is more (float32). Round-off decides their signs
and sizes there, differently in a cell and in its mirror image, and the fraction min(1, room / |push|) jumps
between 0 and 1 on them (the 2D blast lost its symmetry about x = y so). With the tolerance a cell on its bound
cuts such a face flux whatever sign round-off gives the push."""

BOUND_TOLERANCE_EPS = 100.0
"""The tolerance's floor in machine epsilons of the working precision (float64's is below BOUND_TOLERANCE)."""

EXCHANGE = 1.0 / 6.0
"""Fraction per face of the positive exchange base (the B-spline's weight of a neighbour at rest)."""

Base = AbstractKernel | tuple[AbstractKernel, ...]
"""A positive base kernel, or one per grid axis from axis 0 (a product of non-negative kernels is non-negative)."""

EXCHANGE_PER_CELL_MOVED = 0.25
"""The exchange fraction of a face is at most this times the larger displacement (in cells) of its two particles.
A fixed fraction per remesh is a diffusion c h^2 / dt, which grows without bound as dt shrinks at a fixed h (the
hot centre of a blast sets a small dt for the whole grid) and spreads a shock into the gas at rest ahead of it,
where the limiter falls back to the base; capped by the displacement, the exchange diffuses like an upwind flux,
at most |u| h / 4, and vanishes where the gas is at rest (the hat alone is the identity there)."""


def antidiffusive_fluxes(lam: Float[Array, " d *grid"], q: Array, kernel: AbstractKernel, base: Base) -> list[Array]:
    """Phi_a at faces j + 1/2 (stored at index j) with remesh_kernel(q) = remesh_base(q) - sum_a D_a(Phi_a)."""
    return _fluxes(*_weights(lam, kernel, base), q)


def _per_axis(base: Base, ndim: int) -> tuple[AbstractKernel, ...]:
    """The base kernel of each of the `ndim` axes: a per-axis tuple is read from axis 0 on, so a polar base (r,
    theta) serves the radial1d model of the same run with its r kernel."""
    if isinstance(base, AbstractKernel):
        return (base,) * ndim
    if len(base) < ndim:
        raise ValueError(f"a per-axis positive base needs a kernel per grid axis: {len(base)} for {ndim} axes")
    return tuple(base[:ndim])


def _stacked_weights(kernel: AbstractKernel, lam: Array, shifts: tuple[int, ...]) -> Array:
    """W(s - lam) stacked per axis and shift s in `shifts` (d, len(shifts), *grid)."""
    return jnp.stack([jnp.stack([kernel(s - lam[a]) for s in shifts]) for a in range(lam.shape[0])])


def _radius(w: Array) -> int:
    """The stencil radius R of weights stacked on the shifts -R .. R."""
    return (w.shape[1] - 1) // 2


def _shift_terms(w: Array, q: Array) -> Array:
    """Remeshing with stacked weights: the sum of shift(W_key * q, key) over the shifts, paired by
    `symmetric_sum`."""
    r = _radius(w)
    return shifted_sum(tuple(w[a] for a in range(w.shape[0])), (-r,) * w.shape[0], q, symmetric_sum)


def shifted_sum(weights: tuple[Array, ...], starts: tuple[int, ...], q: Array, combine) -> Array:
    """combine({key: shift(prod_b weights[b][key_b - starts[b]] * q, key)}) over the keys of the weights' shifts.

    Its tangent is one sum over the keys of shift(W_key q_dot + W_key_dot q, key), W_key_dot the product rule's
    sum over the axes whose weights move: one pass over the shifts for every input that moves, not one each.
    Its transpose gathers (static windows of the once-padded cotangent, not the transposes of the shifts): in q,
    sum_key W_key(j) ct[j + key]; in the weights of axis b, per shift of axis b, the other axes' weights times
    that gather times q summed over the stacked fields. The value is the sum of the same products in the same
    order.
    """
    ndim = len(weights)
    lead = q.ndim - ndim
    keys = list(itertools.product(*[range(s, s + w.shape[0]) for s, w in zip(starts, weights, strict=True)]))
    radius = max(max(abs(k) for k in key) for key in keys)

    def weight(ws, key, skip=None):
        out = None
        for b in range(ndim):
            if b != skip:
                wb = ws[b][key[b] - starts[b]]
                out = wb if out is None else out * wb
        return out

    def forward(ws, x):
        return combine({key: shift(weight(ws, key) * x, key, lead) for key in keys})

    def gathered(ct):
        ct_pad = pad_grid(ct, radius, lead)
        return {key: window(ct_pad, tuple(-k for k in key), lead, radius) for key in keys}

    def tangent_of(with_x: bool, moving: tuple[int, ...]):
        """The tangent, linear in (q_dot if with_x, then the weights' tangents of the axes `moving`), and its
        transpose."""

        def lin(res, dots):
            ws, x = res
            w_dot = dict(zip(moving, dots[int(with_x) :], strict=True))
            terms = {}
            for key in keys:
                dw = None
                for b in moving:
                    w, wk = weight(ws, key, skip=b), w_dot[b][key[b] - starts[b]]
                    part = wk if w is None else wk * w
                    dw = part if dw is None else dw + part
                parts = ([weight(ws, key) * dots[0]] if with_x else []) + ([] if dw is None else [dw * x])
                terms[key] = shift(functools.reduce(jnp.add, parts), key, lead)
            return combine(terms)

        def lin_t(res, ct):
            ws, x = res
            g = gathered(ct)
            out = []
            if with_x:
                out.append(functools.reduce(jnp.add, [weight(ws, key) * g[key] for key in keys]))
            if moving:
                by_key = {key: jnp.sum(x * g[key], axis=tuple(range(lead))) if lead else x * g[key] for key in keys}
            for b in moving:
                rows: list[list[Array]] = [[] for _ in range(ws[b].shape[0])]
                for key in keys:
                    w = weight(ws, key, skip=b)
                    rows[key[b] - starts[b]].append(by_key[key] if w is None else w * by_key[key])
                out.append(jnp.stack([functools.reduce(jnp.add, row) for row in rows]))
            return tuple(out)

        return lin, lin_t

    @jax.custom_jvp
    def summed(ws, x):
        return forward(ws, x)

    def summed_jvp(primals, tangents):
        ws, x = primals
        ws_dot, x_dot = tangents
        out = summed(ws, x)
        with_x = not isinstance(x_dot, SymbolicZero)
        moving = tuple(b for b in range(ndim) if not isinstance(ws_dot[b], SymbolicZero))
        if not (with_x or moving):
            return out, jnp.zeros_like(out)
        lin, lin_t = tangent_of(with_x, moving)
        dots = ((x_dot,) if with_x else ()) + tuple(ws_dot[b] for b in moving)
        return out, linear_call(lin, lin_t, (ws, x), dots)

    summed.defjvp(summed_jvp, symbolic_zeros=True)
    return summed(tuple(weights), q)


def _weights(lam: Array, kernel: AbstractKernel, base: Base) -> tuple[Array, Array]:
    """The sharp kernel's and the base kernels' weights, both on the sharp kernel's shifts (a narrower base's are
    zero at the ends)."""
    ndim = lam.shape[0]
    shifts = kernel.shifts()
    sharp = jax.lax.optimization_barrier(_stacked_weights(kernel, lam, shifts))
    bases = _per_axis(base, ndim)
    low = jnp.stack([jnp.stack([bases[a](s - lam[a]) for s in shifts]) for a in range(ndim)])
    return sharp, jax.lax.optimization_barrier(low)


def _fluxes(w_sharp: Array, w_smooth: Array, q: Array) -> list[Array]:
    ndim = w_sharp.shape[0]
    if ndim > 2:
        raise NotImplementedError("the symmetric flux decomposition is written for 1D and 2D grids")
    r = _radius(w_sharp)
    # face weights f(s + 1/2), s = -R .. R - 1: minus the cumulative sum over shifts <= s of (sharp - base)
    face = -jnp.cumsum(w_sharp - w_smooth, axis=1)[:, : 2 * r]
    mean = 0.5 * (w_sharp + w_smooth)
    fluxes = []
    for a in range(ndim):
        weights = tuple(face[b] if b == a else mean[b] for b in range(ndim))
        fluxes.append(shifted_sum(weights, (-r,) * ndim, q, functools.partial(_sum, axis=a)))
    return fluxes


def _sum(terms: dict, axis: int) -> Array:
    """Sum with the flux axis' shift first, so the x-flux of a configuration and the y-flux of its transpose
    add the same terms in the same order (bitwise symmetry about the diagonal)."""
    total = None
    for key in sorted(terms, key=lambda k: (k[axis],) + k[:axis] + k[axis + 1 :]):
        total = terms[key] if total is None else total + terms[key]
    return total


def _sum_of(terms: list[Array]) -> Array:
    """terms[0] + terms[1] + ...: with two terms the sum is the same bits as that of their images (addition
    commutes)."""
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


def _face_divergence(phi: Array, axis: int) -> Array:
    return phi - shift(phi, (1,), axis)


def _internal(u: Array, ndim_mom: int) -> Array:
    """rho e of stacked extensive states (m, m u components, m E) (times the cell volume). Empty cells (the
    zero fill beyond the array) give 0, not 0/0: the callers mask them, but a NaN there poisons the gradient."""
    m, mom, e = u[0], u[1 : 1 + ndim_mom], u[1 + ndim_mom]
    # m <= 0 only in the zero-filled edge of a shifted array, where the caller discards the result; dividing by
    # it there would still put 0 * nan into the gradient.
    return e - 0.5 * component_sum(mom**2) / jnp.where(m > 0.0, m, 1.0)


def _capped_ratio(num: Array, den: Array) -> Array:
    """clip(num / max(den, TINY), 0, 1), forming the quotient only where it lies strictly inside (0, 1).

    Where the clip cuts it off, its cotangent is zero, but d(num / den)/d den = -num / den^2 overflows for tiny
    den and 0 * inf = nan would reach the gradient (reverse mode through every limited remesh).
    """
    den = jnp.maximum(den, 1e-300)
    inside = (num > 0.0) & (num < den)
    ratio = num / jnp.where(inside, den, 1.0)
    return jnp.where(inside, ratio, jnp.where(num >= den, 1.0, 0.0))


def _room(rho0: Array, rhov: Array, lo: Array, hi: Array) -> Array:
    """How far the mass rho0 may move toward the bound that the push rhov drives it to. Rooms and pushes below
    the tolerance (BOUND_TOLERANCE of rho0) count as zero, and a push of zero size meets the nearer bound: the
    same choice in a cell and in its mirror image, whatever the round-off."""
    tol = max(BOUND_TOLERANCE, BOUND_TOLERANCE_EPS * float(jnp.finfo(rho0.dtype).eps)) * rho0
    down, up = rho0 - lo, hi - rho0
    down, up = jnp.where(down < tol, 0.0, down), jnp.where(up < tol, 0.0, up)
    return jnp.where(rhov < -tol, down, jnp.where(rhov > tol, up, jnp.minimum(down, up)))


def admissible_fraction(base: Array, push: Array, n_mom: int, bounds=None) -> Array:
    """Largest c in [0, 1] (secant bound) with base + c push keeping rho and rho e above EPS of base's
    (and the mass within `bounds` = (lo, hi) when given)."""
    # Every quotient divides by where(used, x, 1): a tiny floor such as max(x, 1e-300) keeps the forward pass
    # finite but its derivative 1 / x^2 overflows, and 0 * inf in the unused branch is a NaN gradient.
    rho0, rhov = base[0], push[0]
    c_rho = jnp.where(rhov < 0.0, _capped_ratio((1.0 - EPS) * rho0, -rhov), 1.0)
    if bounds is not None:
        room = _room(rho0, rhov, *bounds)
        c_rho = jnp.minimum(c_rho, _capped_ratio(room, jnp.abs(rhov)))
    g0 = (1.0 - EPS) * _internal(base, n_mom)
    end = base + c_rho * push
    g1 = _internal(end, n_mom) - EPS * _internal(base, n_mom)
    c_e = jnp.where(g1 >= 0.0, 1.0, _capped_ratio(g0, g0 - g1))
    ok = (rho0 > 0.0) & (g0 > 0.0)
    return jnp.where(ok, c_rho * c_e, 0.0)


def _flux_size(phi: Array, scale: Array) -> Array:
    """A dimensionless size of stacked face fluxes: sum over components of |Phi_c| / scale_c."""
    return sum(jnp.abs(phi[c]) / scale[c] for c in range(phi.shape[0]))


def axis_shares(base: Array, fluxes: list[Array], n_mom: int) -> list[Array]:
    """Per cell and axis, the factor 2 / w_a of the bar states U_low -/+ (2 / w_a) Phi, with the convex weights
    w_a of the axes proportional to the size of their antidiffusive fluxes (sum w_a = 1; 1 / ndim where no
    flux). An axis without flux then takes no share: a flow along one axis of a 2D grid is limited as in 1D."""
    ndim = len(fluxes)
    rho, ener = base[0], base[1 + n_mom]
    ok = (rho > 0.0) & (ener > 0.0)
    rho_s, ener_s = jnp.where(ok, rho, 1.0), jnp.where(ok, ener, 1.0)
    mom_s = jnp.sqrt(rho_s * ener_s)
    scale = jnp.stack([rho_s] + [mom_s] * n_mom + [ener_s])
    sizes = []
    for a, phi in enumerate(fluxes):
        sizes.append(_flux_size(phi, scale) + _flux_size(shift(phi, (1,), 1 + a), scale))
    total = sum(sizes)
    out = []
    for size in sizes:
        used = ok & (size > 0.0)
        out.append(jnp.where(used, 2.0 * total / jnp.where(used, size, 1.0), jnp.where(ok, 0.0, 2.0 * ndim)))
    return out


def _exchange(u: Array, vol: Array, lam: Array, axis: int, c: float) -> Array:
    """Face fluxes (j -> j + 1, stored at j) of a positive exchange between neighbouring nodes: node j sends the
    fraction f min(V_j, V_j+1) / V_j of its state, so the net flux f min(V) (U_j / V_j - U_j+1 / V_j+1) is a
    diffusion of the conserved densities: zero for a uniform state on any grid, unlike smoothing the masses.
    f = min(c, EXCHANGE_PER_CELL_MOVED max(|lam_j|, |lam_j+1|)), with lam the displacements along the axis."""
    nxt = (-1,)
    v_next = shift(vol, nxt, axis)
    v_min = jnp.minimum(vol, v_next)
    dens, dens_next = u / vol, shift(u, nxt, 1 + axis) / jnp.where(v_next > 0.0, v_next, 1.0)
    moved = jnp.maximum(jnp.abs(lam), jnp.abs(shift(lam, nxt, axis)))
    return jnp.minimum(c, EXCHANGE_PER_CELL_MOVED * moved) * v_min * (dens - dens_next)


def _neighbourhood(f: Array, op) -> Array:
    """op (min or max) over the 3^d cells around each cell."""
    out = f
    for a in range(f.ndim):
        out = op(op(out, shift(out, (1,), a)), shift(out, (-1,), a))
    return out


def positive_remesh(
    lam: Float[Array, " d *grid"],
    u: Float[Array, " q *grid"],
    n_mom: int,
    *,
    kernel: AbstractKernel,
    base: Base,
    bounded: bool = False,
    volumes: Array | None = None,
    diffusion: float = 0.0,
    split_by_flux: bool = False,
    particle_volumes: Array | None = None,
) -> Array:
    """Remesh stacked extensive states (m, m u, m E) with `kernel`, limited toward the positive `base` so that
    rho > 0 and rho e > 0.

    With `bounded`, each node's density also stays within the range of the low-order result and of the particles
    in its 3^d neighbourhood (Zalesak's bounds): no new extrema at contacts, where viscosity does not act.
    `volumes` are the cells' (each particle's mass is its cell's density times that volume); without them masses
    are compared, which is the same only where the volumes are equal (Cartesian grids). `particle_volumes` (the
    particles' own, after the update) give the bounds the particles' densities m / V_p: the gas a shock has
    compressed in this step may reach the node; without them the particles count at their cells' volumes, and
    the bounds clip the density peak behind a shock. With `split_by_flux`, the
    bar states' convex weights go to the axes in proportion to their fluxes (`axis_shares`), else equally.
    """
    ndim = lam.shape[0]
    n = 2 * ndim

    def low_fluxes_and_shares(lam, u):
        w_sharp, w_smooth = _weights(lam, kernel, base)
        low, fluxes = _shift_terms(w_smooth, u), _fluxes(w_sharp, w_smooth, u)
        if diffusion > 0.0:
            vol = jnp.ones_like(u[0]) if volumes is None else volumes
            exchange = [_exchange(low, vol, lam[a], a, diffusion) for a in range(ndim)]
            # the axes' divergences summed before they meet low: low - D_x - D_y would round differently from its
            # image under x <-> y
            low = low - _sum_of([_face_divergence(phi, 1 + a) for a, phi in enumerate(exchange)])
            fluxes = [phi - x for phi, x in zip(fluxes, exchange, strict=True)]
        if not (ndim > 1 and split_by_flux):
            return low, fluxes, None
        return low, fluxes, [(k, shift(k, (-1,), a)) for a, k in enumerate(axis_shares(low, fluxes, n_mom))]

    # Computed apart: each is read at several offsets below, and the shares, fused into the limiter, would be
    # recomputed in every reader.
    low, fluxes, factors = computed_apart(low_fluxes_and_shares, lam, u)
    if factors is None:
        factors = [(n, n)] * ndim
    correction = None
    bounds = None
    if bounded:  # local extremum diminishing: within the range of the low-order state and the particles nearby
        rho_low, rho_p = (low[0], u[0]) if volumes is None else (low[0] / volumes, u[0] / volumes)
        if particle_volumes is not None and volumes is not None:
            rho_p = u[0] / jnp.where(particle_volumes > 0.0, particle_volumes, volumes)
        lo = jnp.minimum(_neighbourhood(rho_low, jnp.minimum), _neighbourhood(rho_p, jnp.minimum))
        hi = jnp.maximum(_neighbourhood(rho_low, jnp.maximum), _neighbourhood(rho_p, jnp.maximum))
        bounds = (lo, hi) if volumes is None else (lo * volumes, hi * volumes)
    for a, phi in enumerate(fluxes):
        ax = 1 + a

        def limited(low, phi, factors, bounds, a=a, ax=ax):
            k_left, k_right = factors
            left = admissible_fraction(low, -k_left * phi, n_mom, bounds)
            rb = None if bounds is None else (shift(bounds[0], (-1,), a), shift(bounds[1], (-1,), a))
            right = admissible_fraction(shift(low, (-1,), ax), k_right * phi, n_mom, rb)
            return jnp.minimum(left, right) * phi

        # Computed apart on 2D grids: the divergence reads the limited flux at two offsets, and XLA would fuse the
        # fractions (and, under jax.jvp or jax.vjp, their derivatives) into each read. A 1D row is short enough
        # that fusing costs nothing measurable, and the 1D results keep the bits they had.
        args = (low, phi, factors[a], bounds)
        div = _face_divergence(computed_apart(limited, *args) if ndim > 1 else limited(*args), ax)
        correction = div if correction is None else correction + div
    return low - correction


class PositiveRemesher(AbstractRemesher):
    """Remeshing with the sharp `kernel` (M'4) made positivity-preserving by flux correction toward the positive
    `base` (and optional local bounds); interpolation with `kernel`.

    With `repair_particles` (the default) the particles that the update left below the internal-energy floor are
    first repaired conservatively (`repair.py`): the flux correction can only keep admissible particles so."""

    kernel: AbstractKernel = eqx.field(default_factory=MPrime4)
    bounded: bool = eqx.field(static=True, default=False)
    base: Base = eqx.field(default_factory=CubicBSpline)
    """The positive low-order kernel, or one per grid axis: the cubic B-spline (smoothing: robust at strong shocks,
    but it changes cell masses at rest where volumes vary) or the hat (the identity at rest on any grid, but too
    weak alone for the strongest shocks and rarefactions)."""
    repair_particles: bool = eqx.field(static=True, default=True)
    diffusion: float = eqx.field(static=True, default=0.0)
    """c of the positive exchange added to the base (0: none; EXCHANGE with the hat: exact at rest on any grid)."""
    split_by_flux: bool = eqx.field(static=True, default=False)
    """Split the bar states' weights between the axes by their fluxes (`axis_shares`): polar grids, where a
    symmetric flow moves along r only and the 1D model must be reproduced. On Cartesian Noh the equal split was
    the more accurate, so it stays the default there."""

    def __check_init__(self):
        for b in self.base if isinstance(self.base, tuple) else (self.base,):
            if not b.nonnegative:
                raise ValueError(
                    f"PositiveRemesher: the base kernel {type(b).__name__} has negative weights, so the low-order "
                    "remesh would not keep rho e >= 0"
                )
            if b.radius > self.kernel.radius:
                raise ValueError(
                    f"PositiveRemesher: the base kernel {type(b).__name__} (radius {b.radius}) is wider than the "
                    f"sharp kernel {type(self.kernel).__name__} (radius {self.kernel.radius}); the antidiffusive "
                    "fluxes are written on the sharp kernel's stencil"
                )
        if self.repair_particles and self.kernel.radius > DONOR_RADIUS:
            raise ValueError(
                f"PositiveRemesher: the particle repair donates within {DONOR_RADIUS} cells (the reach of a "
                f"kernel of that radius), less than the radius {self.kernel.radius} of "
                f"{type(self.kernel).__name__}; widen repair.DONOR_RADIUS or set repair_particles=False"
            )

    @property
    def limiter_radius(self) -> int:
        """A face's limiter reads the low-order states of its two cells (+1), their local bounds (+1), and the
        positive exchange of the base its neighbours (+1)."""
        return 1 + int(self.bounded) + int(self.diffusion != 0.0)

    @property
    def repair_radius(self) -> int:
        return REPAIR_RADIUS if self.repair_particles else 0

    @property
    def compiles_slowly(self) -> bool:
        """The limiter and the repair compile slowly: a two-level program runs their stages as loops."""
        return True

    def repair(self, mass, mom0, ener0, mom, ener, groups=None, inert=None):
        if not self.repair_particles:
            return mom, ener
        return repair_particles(mass, mom0, ener0, mom, ener, groups, inert)

    def remesh_conserved(self, lam, conserved, n_mom, extra=None, volumes=None, particle_volumes=None):
        out = positive_remesh(
            lam,
            conserved,
            n_mom,
            kernel=self.kernel,
            base=self.base,
            bounded=self.bounded,
            volumes=volumes,
            diffusion=self.diffusion,
            split_by_flux=self.split_by_flux,
            particle_volumes=particle_volumes,
        )
        return out, None if extra is None else remesh(self.kernel, lam, extra)
