"""Whether a run's precision resolves its internal energy: float32 does not for cold, fast gas (Noh, p0 = 1e-6).

The particles carry the total energy E, and the internal energy is E minus the kinetic energy, so every rounding
of E moves rho e by eps E / (rho e) relative. With rho e / E = 3e-6 (cold Noh's inflow) that is 4 % per rounding
in float32 (eps = 1.2e-7). In float32 the rounding noise in rho e grows around the inflow rings of cold Noh
until the polar and radial runs stop with p < 0 long before t_end (the Cartesian quarter domain happened to
finish), while warm Noh (`noh_paper`, rho e / E = 3e-3) runs; the runs are recorded in docs/design-decisions.md,
"float32 and cold gas: warn, do not patch".

A run whose initial state is that unresolved is warned about before it starts, and if it goes unphysical its
failure message says so: the cure is float64, not a smaller step.
"""

from __future__ import annotations

import warnings

import numpy as np

from .state import State

CURE = "use precision.x64 = true"
"""What the warning and the failure message advise."""

RESOLUTION_LIMIT = 1e-3
"""Warn where one rounding of E moves rho e by more than this fraction (eps E / (rho e)). In float32 that is
E / (rho e) > 8400: for gamma = 5/3, flow faster than Mach 120 (cold Noh's inflow: Mach 775)."""


class PrecisionWarning(UserWarning):
    """The working precision cannot resolve the internal energy of the state."""


def rounding_of_internal_energy(states: tuple[State, ...]) -> float:
    """max over cells of eps E / (rho e): the relative change of rho e that one rounding of E makes (inf where
    rho e rounds to zero or below)."""
    worst = 0.0
    for s in states:
        # remeshing.repair.internal_energy's formula, in numpy float64 on the stored values: in jax it would be computed
        # in the working precision (float32), adding the rounding it is meant to measure
        rho, mom, ener = (np.asarray(a, np.float64) for a in (s.rho, s.mom, s.ener))
        internal = ener - 0.5 * np.sum(mom**2, axis=0) / rho
        eps = np.finfo(np.asarray(s.ener).dtype).eps
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(internal > 0.0, eps * np.abs(ener) / internal, np.inf)
        worst = max(worst, float(np.max(ratio)))
    return worst


def unresolved_message(states: tuple[State, ...]) -> str | None:
    """What the states' precision does to their internal energy, if it cannot resolve it, else None."""
    rounding = rounding_of_internal_energy(states)
    if rounding <= RESOLUTION_LIMIT:
        return None
    size = "all of it" if not np.isfinite(rounding) else f"{rounding:.1%}"
    return (
        f"{np.asarray(states[0].ener).dtype} does not resolve the internal energy of this cold, fast gas (one "
        f"rounding of the total energy moves rho e by {size})"
    )


def warn_if_unresolved(states: tuple[State, ...]) -> str | None:
    """Warn (PrecisionWarning) if the states' internal energy is unresolved; returns `unresolved_message`."""
    message = unresolved_message(states)
    if message is not None:
        warnings.warn(
            f"{message}: expect noise in e and p and an unphysical stop; {CURE}",
            PrecisionWarning,
            stacklevel=3,
        )
    return message
