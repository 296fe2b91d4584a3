"""Noh's artificial heat flux within the explicit stability limit of the step (`physics.capped_conductivity`): a
conductivity that an acoustically stable dt cannot carry is capped, so the heat flux diffuses instead of growing
modes from round-off."""

import jax
import numpy as np

from pgamr_jax import load_config
from pgamr_jax.physics import HEAT_FLUX_DIFFUSION_NUMBER, capped_conductivity
from pgamr_jax.runner import run

jax.config.update("jax_enable_x64", True)


def test_the_cap_is_the_diffusion_number_along_each_axis():
    """kappa dt / (rho h^2) is at most HEAT_FLUX_DIFFUSION_NUMBER, and a conductivity below the cap is kept."""
    rho, h, dt = np.array([1.0, 2.0, 0.5]), 0.01, 1e-3
    limit = HEAT_FLUX_DIFFUSION_NUMBER * rho * h**2 / dt
    kappa = np.array([0.5, 2.0, 1.0]) * limit
    got = np.asarray(capped_conductivity(kappa, rho, h, dt))
    np.testing.assert_allclose(got, np.minimum(kappa, limit), rtol=1e-15)
    assert got[0] == kappa[0]


def test_a_strong_heat_flux_keeps_the_entropy_wave_within_its_range():
    """The entropy wave (p = 1, rho = 1 +/- 0.2, so e between 1 / (0.4 1.2) and 1 / (0.4 0.8)) with g1 = 5: the
    sound-speed term alone makes kappa dt / (rho h^2) = g1 c dt / h about 1.1, twice RK2's limit, and without the
    cap e leaves its initial range (0.82 to 4.8 after 0.2). Capped, the heat flux is a diffusion of e and e stays
    within the range it started in."""
    cfg = load_config("entropy_wave", ["grid.n=[64]", "time.t_end=0.2", "viscosity.g1=5.0"])
    result = run(cfg)
    assert result.failure is None
    e = result.fields()["e"]
    e_lo, e_hi = 1.0 / (0.4 * 1.2), 1.0 / (0.4 * 0.8)
    assert e_lo <= e.min() and e.max() <= e_hi, (e.min(), e.max())


def test_the_summary_counts_the_steps_whose_heat_flux_was_capped():
    """On the entropy wave g1 c dt / h is about 1.1 at g1 = 5 (capped in every step) and 0.04 at g1 = 0.2 (never).
    On the polar grid at g1 = 0.1 the radial number is about 0.015, while near the origin the arc r dtheta is
    shorter than dr and the angular conductivity is capped in every step: that cap is the grid's, not the
    coefficients', and is not counted."""
    wave = ["grid.n=[64]", "time.t_end=0.05"]
    strong = run(load_config("entropy_wave", [*wave, "viscosity.g1=5.0"]))
    weak = run(load_config("entropy_wave", [*wave, "viscosity.g1=0.2"]))
    assert strong.steps > 0 and strong.carry.heat_flux_capped_steps.tolist() == [strong.steps]
    assert weak.steps > 0 and weak.carry.heat_flux_capped_steps.tolist() == [0]
    polar = ["grid.n=[40]", "grid.r_max=0.1", "time.t_end=0.01", "viscosity.g1=0.1", "viscosity.g2=0.0"]
    result = run(load_config("noh_polar", polar))
    assert result.failure is None and result.steps > 0
    assert result.carry.heat_flux_capped_steps.tolist() == [0]


def test_calibrated_coefficients_keep_the_polar_noh_symmetric():
    """The coefficients that calibrating the paper's run found (c_q = 0.19, c_l = 0.0033, g1 = 0.28, g2 = 3),
    on the polar grid at the paper's dt: near the origin the arc r dtheta is shorter than dr, and uncapped the
    angular heat flux there grows sector modes from round-off until the pressure goes negative (step 62,
    t = 0.031). Capped, the run ends as symmetric as it began."""
    overrides = ["grid.n=[100]", "grid.r_max=0.25", "time.t_end=0.04"]
    overrides += ["viscosity.c_q=0.19", "viscosity.c_l=0.0033", "viscosity.g1=0.28", "viscosity.g2=3.0"]
    result = run(load_config("noh_polar", overrides))
    assert result.failure is None
    assert result.errors()["asymmetry"] <= 1e-10
    assert int(result.carry.heat_flux_capped_steps[0]) > 0  # g2 |div u| dt at the shock is past the limit
