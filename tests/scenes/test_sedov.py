"""Sedov-Taylor blast wave: the exact similarity solution (Kamm & Timmes 2007) and the solver against it."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax import cli, load_config
from pgamr_jax.exact import SedovFunctions, sedov_alpha, sedov_shock, sedov_solution
from pgamr_jax.exact.sedov import AREA
from pgamr_jax.remeshing.kernels import LinearHat, MPrime4
from pgamr_jax.remeshing.positive import EXCHANGE, positive_remesh
from pgamr_jax.runner import build, run, set_precision

ROOT = Path(__file__).resolve().parents[2]

GAMMAS_J = [(g, j) for g in (1.4, 5.0 / 3.0) for j in (1, 2, 3)]


def _ids(gj):
    return f"gamma{gj[0]:.3g}-j{gj[1]}"


# -- the exact solution ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("gamma", "j", "alpha", "rel"),
    [
        (1.4, 3, 0.851072, 1e-6),  # Kamm & Timmes' quad-precision value; ExactPack's standard spherical energy
        (5.0 / 3.0, 3, 0.493590, 2e-6),  # xi0 = 1.151666
        (1.4, 2, 0.984074, 1e-6),  # computed here; ExactPack's 0.311357 puts the shock at 0.749994 (below)
        (1.4, 1, 0.538743, 1e-6),  # computed here; Kamm & Timmes' double-precision Table 4: 0.538548
    ],
)
def test_alpha(gamma, j, alpha, rel):
    assert sedov_alpha(gamma, j) == pytest.approx(alpha, rel=rel)


@pytest.mark.parametrize(
    ("j", "e0", "r2", "rel"), [(1, 0.0673185, 0.5, 2e-4), (2, 0.311357, 0.75, 1e-5), (3, 0.851072, 1.0, 1e-6)]
)
def test_standard_energies_put_the_shock_where_published(j, e0, r2, rel):
    """ExactPack's / Kamm & Timmes' standard cases (gamma = 1.4, rho0 = 1, t = 1): shock at 0.5, 0.75, 1. The
    planar energy has six digits of K&T's double-precision alpha = 0.538548, 3.6e-4 below ours: 1.2e-4 in r2."""
    assert sedov_shock(1.0, 1.4, j, e0).radius == pytest.approx(r2, rel=rel)


@pytest.mark.parametrize(("j", "i1"), [(1, 0.197928), (2, 0.0654053), (3, 0.0296269)])
def test_energy_integral_i1_matches_kamm_timmes_table_4(j, i1):
    assert SedovFunctions(1.4, j).integrals[0] == pytest.approx(i1, rel=5e-6)


@pytest.mark.parametrize(
    ("j", "v", "expected"),
    [  # (lambda, f, g, h) of Kamm & Timmes' Tables 1-3, gamma = 1.4, printed to four digits
        (3, 0.3300, (0.9913, 0.9814, 0.8388, 0.9116)),
        (3, 0.3000, (0.8747, 0.7872, 0.1508, 0.4674)),
        (3, 0.2870, (0.6788, 0.5844, 0.0174, 0.3732)),
        (2, 0.4050, (0.9644, 0.9374, 0.6281, 0.7829)),
        (2, 0.3640, (0.7242, 0.6327, 0.0718, 0.4074)),
        (1, 0.5300, (0.9013, 0.8598, 0.5159, 0.6922)),
        (1, 0.4800, (0.4912, 0.4244, 0.0641, 0.4037)),
    ],
)
def test_similarity_functions_match_kamm_timmes_tables(j, v, expected):
    """Within 1e-3 of the four printed digits (largest difference 9e-4, in g at V = 0.33, where dg/dV = 34:
    a V rounded in the table by 3e-5 explains it)."""
    np.testing.assert_allclose(SedovFunctions(1.4, j).of_v(v), expected, atol=1e-3)


def _radial_quadrature(r2, n_panels=400, order=8):
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, r2, n_panels + 1)
    mid, half = 0.5 * (edges[1:] + edges[:-1]), 0.5 * (edges[1:] - edges[:-1])
    return (mid[:, None] + half[:, None] * x).ravel(), (half[:, None] * w).ravel()


@pytest.mark.parametrize(("gamma", "j"), GAMMAS_J, ids=[_ids(gj) for gj in GAMMAS_J])
def test_profile_holds_e0_and_the_swept_mass(gamma, j):
    """Integrating the profile in r (Gauss-Legendre, independent of the quadrature in s behind alpha): the
    energy behind the shock is e0 and the mass is the swept-up rho0 A r2^j / j, both to 1e-7."""
    e0, rho0, t = 0.7, 1.3, 0.8
    r2 = sedov_shock(t, gamma, j, e0, rho0).radius
    r, w = _radial_quadrature(r2)
    rho, u, p = sedov_solution(r, t, gamma, j, e0, rho0)
    dv = AREA[j] * r ** (j - 1) * w
    assert np.sum((0.5 * rho * u**2 + p / (gamma - 1.0)) * dv) == pytest.approx(e0, rel=1e-7)
    assert np.sum(rho * dv) == pytest.approx(rho0 * AREA[j] * r2**j / j, rel=1e-7)


@pytest.mark.parametrize(("gamma", "j"), GAMMAS_J, ids=[_ids(gj) for gj in GAMMAS_J])
def test_rankine_hugoniot_at_the_shock(gamma, j):
    """Just behind the shock (r = r2 (1 - 1e-9)) the state satisfies the jump conditions into gas at rest with
    p = 0, moving at U = dr2/dt: mass, momentum and energy fluxes in the shock frame, to 1e-7."""
    e0, rho0, t = 1.0, 1.0, 1.0
    shock = sedov_shock(t, gamma, j, e0, rho0)
    rho, u, p = (float(a[0]) for a in sedov_solution(np.array([shock.radius * (1 - 1e-9)]), t, gamma, j, e0, rho0))
    us = shock.speed
    assert us == pytest.approx(2.0 / (j + 2.0) * shock.radius / t, rel=1e-14)
    w = us - u  # post-shock speed relative to the shock
    assert rho * w == pytest.approx(rho0 * us, rel=1e-7)
    assert p + rho * w**2 == pytest.approx(rho0 * us**2, rel=1e-7)
    assert p / ((gamma - 1.0) * rho) + p / rho + 0.5 * w**2 == pytest.approx(0.5 * us**2, rel=1e-7)


def test_shock_radius_scaling():
    """r2 = xi0 (E t^2 / rho0)^(1/(j+2)) with xi0 = alpha^(-1/(j+2)) (Taylor's 1.033 for gamma = 1.4, j = 3)."""
    for j in (1, 2, 3):
        xi0 = sedov_alpha(1.4, j) ** (-1.0 / (j + 2))
        for e0, rho0, t in ((1.0, 1.0, 1.0), (3.0, 0.5, 0.2), (1e-3, 2.0, 7.0)):
            r2 = sedov_shock(t, 1.4, j, e0, rho0).radius
            assert r2 == pytest.approx(xi0 * (e0 * t**2 / rho0) ** (1.0 / (j + 2)), rel=1e-14)
    assert sedov_alpha(1.4, 3) ** -0.2 == pytest.approx(1.033, abs=5e-4)


@pytest.mark.parametrize(("gamma", "j"), GAMMAS_J, ids=[_ids(gj) for gj in GAMMAS_J])
def test_profile_solves_the_euler_equations(gamma, j):
    """Centred differences in r and t of the exact solution at interior points 0.3 < r / r2 < 0.97: the
    residuals of mass, momentum and entropy transport are below 1e-6 of the equations' largest term."""
    e0, t = 1.0, 1.0
    r2 = sedov_shock(t, gamma, j, e0).radius
    r = r2 * np.linspace(0.3, 0.97, 9)
    h, k = 1e-5 * r2, 1e-5 * t

    def sol(rr, tt):
        return sedov_solution(rr, tt, gamma, j, e0)

    rho, u, p = sol(r, t)
    (rho_rp, u_rp, p_rp), (rho_rm, u_rm, p_rm) = sol(r + h, t), sol(r - h, t)
    (rho_tp, u_tp, p_tp), (rho_tm, u_tm, p_tm) = sol(r, t + k), sol(r, t - k)
    flux_p, flux_m = (r + h) ** (j - 1) * rho_rp * u_rp, (r - h) ** (j - 1) * rho_rm * u_rm
    mass = (rho_tp - rho_tm) / (2 * k) + (flux_p - flux_m) / (2 * h * r ** (j - 1))
    mom = (u_tp - u_tm) / (2 * k) + u * (u_rp - u_rm) / (2 * h) + (p_rp - p_rm) / (2 * h * rho)
    s = lambda a, b: b * a**-gamma  # noqa: E731
    ent = (s(rho_tp, p_tp) - s(rho_tm, p_tm)) / (2 * k) + u * (s(rho_rp, p_rp) - s(rho_rm, p_rm)) / (2 * h)
    assert np.max(np.abs(mass)) < 1e-6 * np.max(np.abs(rho_tp - rho_tm) / (2 * k))
    assert np.max(np.abs(mom)) < 1e-6 * np.max(np.abs(p_rp - p_rm) / (2 * h * rho))
    assert np.max(np.abs(ent)) < 1e-6 * np.max(np.abs(s(rho_tp, p_tp) - s(rho_tm, p_tm)) / (2 * k))


def test_centre_and_outside():
    """rho -> 0 and u -> 0 at the centre with a finite central pressure; ambient state outside."""
    rho, u, p = sedov_solution(np.array([1e-12, 0.5, 2.0]), 1.0, 1.4, 3, 0.851072, p0=1e-5)
    assert rho[0] < 1e-30 and abs(u[0]) < 1e-10 and 0.3 < p[0] / sedov_shock(1.0, 1.4, 3, 0.851072).p < 0.4
    assert (rho[2], u[2], p[2]) == (1.0, 0.0, 1e-5)


def test_gamma_without_a_standard_solution_is_refused():
    with pytest.raises(ValueError, match="physics.gamma"):
        SedovFunctions(2.0, 3)
    rc = cli.main(["run", "sedov_planar", "--set", "physics.gamma=2.0", "--quiet", "--out", "/nonexistent/x"])
    assert rc == 2


def test_cartesian_grid_must_start_at_or_contain_the_origin():
    with pytest.raises(ValueError, match="grid.lo"):
        load_config("sedov_2d", ["grid.lo=[0.1, 0.0]"])


# -- the solver ----------------------------------------------------------------------------------------------


def test_deposit_puts_e0_in_the_domain():
    """All of e0 in the first cell on radial1d; a quarter of it in the corner cell of the quarter domain."""
    for preset, share, cells in (("sedov_spherical", 1.0, 1), ("sedov_2d", 0.25, 1)):
        problem = build(load_config(preset, ["grid.n=[40]" if "2d" not in preset else "grid.n=[40, 40]"]))
        vol = np.asarray(problem.solver.geometry.volumes(0))
        s = problem.initial
        ambient = problem.scene.p0 / 0.4
        extra = (np.asarray(s.ener) - ambient) * vol
        assert np.sum(extra) == pytest.approx(share * problem.scene.e0, rel=1e-12)
        assert np.count_nonzero(extra > 1e-9) == cells


@pytest.mark.parametrize(
    ("k", "l1", "shock", "peak"),
    [(1, 0.068, 0.012, 4.45), (2, 0.071, 0.012, 4.24), (3, 0.125, 0.012, 4.1)],
    ids=["planar", "cylindrical", "spherical"],
)
def test_radial_sedov_at_n100(k, l1, shock, peak):
    """Limiter bounded_mapped, N = 100 (dr = 0.012), t = 1, the presets (c_l = 0; c_q = 0.5, 0.1, 0.5; cfl 0.6,
    0.4, 0.4): reaches t_end (so rho > 0, p >= 0); mass and energy kept to round-off; L1(rho), shock radius and
    ring-averaged peak against the exact solution (measured: L1 0.0618, 0.0644, 0.112; shock 0.004 out, 0.006 in,
    0.008 out; peak 4.69, 4.46, 4.26 of 6). The bounds allow about 10 % on L1, 5 % on the peak and a cell on the
    shock. The planar and cylindrical presets before (cfl 0.4, c_q = 0.5) gave L1 0.080 and 0.073, peak 3.96 and
    4.38. With the exchange a fixed 1/6 per remesh,
    the bounds taking the particles at their cells' volumes and c_q = 1, c_l = 0.5 (the settings before), the
    same runs gave L1 0.108, 0.158, 0.265, shock 0.016, 0.042, 0.044 and peak 3.18, 2.77, 2.56: every L1 and
    peak bound fails there."""
    preset = {1: "sedov_planar", 2: "sedov_cylindrical", 3: "sedov_spherical"}[k]
    cfg = load_config(preset, ["grid.n=[100]"])
    result = run(cfg)
    assert result.failure is None and result.time == 1.0
    vol = np.asarray(result.problem.solver.geometry.volumes(0))
    before = np.asarray(result.problem.initial.totals(vol))
    after = np.asarray(result.state.totals(vol))
    drift = np.abs(after[[0, -1]] - before[[0, -1]]) / before[[0, -1]]  # mass, energy
    assert np.all(drift <= 1e-10), drift  # round-off over up to 2908 steps (measured 5.7e-12)
    err = result.errors()
    assert err["l1_rho"] <= l1 and abs(err["shock_radius"] - err["shock_radius_exact"]) <= shock, err
    assert err["peak_rho"] >= peak, err


def test_spherical_blast_against_the_peer_case_at_n200():
    """Spherical Sedov, gamma = 1.4, e0 = 2, t = 0.4 (shock at 0.822), on [0, 1.2] with N = 200 (half the
    benchmark's grid, for time): L1(rho) over r < 1.25 r_s, peak and shock against the exact solution (measured
    0.0646, 4.81 of 6, 0.822; bounds 0.07, 4.6 and one cell). The settings before (see the test above) gave
    0.198, 3.05 and 0.846, four cells too far out. At N = 400 (bench/studies/sedov_scan.py) the figures are 0.048,
    5.33 and 0.825, against jf1uids' 0.063, 4.84 and 0.828 on the same grid."""
    result = run(load_config("sedov_spherical", ["scene.e0=2", "time.t_end=0.4", "grid.n=[200]"]))
    assert result.failure is None
    err = result.errors()
    assert err["l1_rho_shocked"] <= 0.07 and err["peak_rho"] >= 4.6, err
    assert abs(err["shock_radius"] - err["shock_radius_exact"]) <= 1.2 / 200, err


def test_quarter_domain_sedov_is_symmetric_and_conservative():
    """sedov_2d at 40^2 (h = 0.025) to t = 0.3, as compiled by default (fused multiply-adds round the x and y
    parts of a sum differently at 1e-16): symmetric about x = y to 1e-12 (measured 4.1e-15); mass and energy
    kept to round-off (symmetry planes, gas at rest at the outer edges); L1(rho) <= 0.07, the shock within a cell
    of the exact 0.411 and the ring-averaged peak at least 2.55 (measured at the preset's cfl 0.8: 0.061, 0.425
    and 2.72; at cfl 0.4, twice the steps, L1 was 0.075: the bound catches that). Mutation: with the density
    bounds' round-off tolerance at zero (`positive.BOUND_TOLERANCE`, read when the step is traced) a cell on its
    bound cuts or passes its face flux on the sign of a round-off push, unlike its mirror image, and the
    asymmetry is 5.6e-4."""
    result = run(load_config("sedov_2d", ["grid.n=[40, 40]", "time.t_end=0.3"]))
    assert result.failure is None
    vol = np.asarray(result.problem.solver.geometry.volumes(0))
    before, after = (np.asarray(s.totals(vol)) for s in (result.problem.initial, result.state))
    assert abs(after[0] - before[0]) <= 1e-12 * before[0] and abs(after[-1] - before[-1]) <= 1e-12 * before[-1]
    err = result.errors()
    assert err["asymmetry"] <= 1e-12, err
    assert err["l1_rho"] <= 0.07 and err["peak_rho"] >= 2.55, err
    assert abs(err["shock_radius"] - err["shock_radius_exact"]) <= 0.025, err
    assert math.isclose(err["shock_radius_exact"], 0.75 * 0.3**0.5, rel_tol=1e-4)


QUARTER_DOMAIN = """
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
from pgamr_jax import load_config, run
result = run(load_config("sedov_2d", ["grid.n=[40, 40]", "time.t_end=0.3"]))
json.dump({"failure": result.failure, **result.errors()}, sys.stdout)
"""


def test_quarter_domain_sedov_without_fused_multiply_adds_is_bitwise_symmetric():
    """The same blast compiled without fused multiply-adds (XLA_FLAGS caps the CPU instruction set at AVX, in a
    fresh process: the flag is read when the backend starts): every sum then rounds as its mirror image does, and
    the blast is symmetric about x = y to the last bit."""
    env = dict(os.environ, XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " --xla_cpu_max_isa=AVX").strip())
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    out = subprocess.run(
        [sys.executable, "-c", QUARTER_DOMAIN], env=env, capture_output=True, text=True, timeout=900, check=True
    )
    err = json.loads(out.stdout.strip().splitlines()[-1])
    assert err["failure"] is None
    assert err["asymmetry"] == 0.0, err


def test_quarter_domain_sedov_in_float32_is_symmetric_to_its_round_off(x64):
    """The same blast in float32 to t = 0.1 (52 steps): symmetric about x = y to 1e-5 (measured 6.2e-7), the
    density bounds' tolerance being BOUND_TOLERANCE_EPS epsilons of float32 rather than float64's 1e-10, which is
    below float32's round-off. Mutation: with that floor at zero (`positive.BOUND_TOLERANCE_EPS = 0`, read when the
    step is traced) the asymmetry is 1.7e-4."""
    cfg = load_config("sedov_2d", ["grid.n=[40, 40]", "time.t_end=0.1", "precision.x64=false"])
    set_precision(cfg)
    result = run(cfg)
    assert result.failure is None and result.state.rho.dtype == jnp.float32
    assert result.errors()["asymmetry"] <= 1e-5


def _mirror(stacked):
    """The image under x <-> y of stacked 2D states (m, m u_x, m u_y, m E)."""
    return jnp.swapaxes(stacked[jnp.array([0, 2, 1, 3])], 1, 2)


def test_limited_remesh_is_bitwise_symmetric_about_the_diagonal():
    """The preset's remesh (bounded_mapped: M'4 limited toward the hat with the positive exchange, density bounds
    at the particles' volumes) of a random state symmetric about x = y, op by op: the image of the result is the
    result bit for bit. Each axis's exchange divergence is summed with the other's before it meets the low-order
    state (subtracting them one after the other rounds differently from the mirror image: 4e-16 on this state)."""
    rng = np.random.default_rng(3)
    n = 16

    def sym(a):
        a = jnp.asarray(a)
        return 0.5 * (a + a.T)

    rho, e, vol, p_vol = (sym(rng.uniform(lo, hi, (n, n))) for lo, hi in ((0.5, 2), (0.01, 1), (0.8, 1.2), (0.5, 1.5)))
    ux, lam_x = jnp.asarray(rng.uniform(-1, 1, (n, n))), jnp.asarray(rng.uniform(-0.6, 0.6, (n, n)))
    u, lam = jnp.stack([ux, ux.T]), jnp.stack([lam_x, lam_x.T])
    m = rho * vol
    stacked = jnp.stack([m, m * u[0], m * u[1], m * (e + 0.5 * (u[0] ** 2 + u[1] ** 2))])
    assert jnp.array_equal(stacked, _mirror(stacked))
    with jax.disable_jit():
        out = positive_remesh(
            lam,
            stacked,
            2,
            kernel=MPrime4(),
            base=LinearHat(),
            bounded=True,
            volumes=vol,
            diffusion=EXCHANGE,
            particle_volumes=p_vol,
        )
    assert float(jnp.max(jnp.abs(out - stacked))) > 1e-3  # the particles moved
    assert jnp.array_equal(out, _mirror(out))
