"""Von Neumann stability of one step at a uniform flow (`pgamr_jax.bench.stability`): plain M'4 remeshing with
centred differences grows short acoustic modes in slow flow; the default hyperviscosity c_4 removes them."""

import pytest

from pgamr_jax.bench.stability import spectral_radii
from pgamr_jax.config import HYPERVISCOSITY

MACHS = (0.05, 0.2, 0.4)
"""Inside the unstable band 0 < U / c < 0.5 (the growth peaks near 0.2)."""


@pytest.mark.parametrize("sigma", [0.2, 0.8])
def test_default_hyperviscosity_keeps_the_spectral_radius_at_one(sigma):
    """Measured on n = 64 (bench/studies/linear_stability.py): the smallest c_4 for radius 1 is 0.058 at sigma = 0.2
    and 0.048 at 0.8, below the default 0.1. The radius is exactly 1 (the conserved mean), to round-off."""
    radii = spectral_radii(sigma, MACHS, n=32, overrides=["numerics.kernel=mp4", "numerics.limiter=none"])
    assert max(radii) == pytest.approx(1.0, abs=1e-9), radii


@pytest.mark.parametrize("limiter", ["none", "positive"])
def test_without_hyperviscosity_slow_flow_grows(limiter):
    """The hazard the default removes, as measured at n = 64 (1.054 at sigma = 0.4, U / c = 0.2): the same step with
    c_4 = 0 grows a mode by more than 3 % a step, with and without the positivity limiter (inactive on smooth
    states); at rest it is neutral."""
    radii = spectral_radii(0.4, (0.0, 0.2), n=32, overrides=[f"numerics.limiter={limiter}", "viscosity.c_4=0.0"])
    assert radii[0] == pytest.approx(1.0, abs=1e-9)
    assert radii[1] > 1.03, radii


def test_half_the_default_is_not_enough_at_small_sigma():
    """The default is measured, not arbitrary: at sigma = 0.2 the threshold is 0.058 (n = 64), so c_4 = 0.5 *
    default = 0.05 still lets a mode grow."""
    radii = spectral_radii(0.2, (0.1, 0.2), n=64, overrides=[f"viscosity.c_4={0.5 * HYPERVISCOSITY!r}"])
    assert max(radii) > 1.0 + 1e-6, radii
