"""The remeshers that `make_remesher` builds from a kernel name and a limiter name.

Each pair's remeshed arrays on fixed random inputs are compared with values stored in `data/remesher_pairs.npz`
(written by running this file as a script), so that a refactor of the
remeshing family is checked against the results it had before. The inputs have density and energy jumps of
several decades and displacements up to 0.9 cells, so that the positive limiters act (checked below: they differ
from plain M'4) and every branch of the flux correction is exercised.
"""

import dataclasses
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.remeshing import KERNELS, LEGACY_KERNELS, LIMITERS, make_remesher

DATA = Path(__file__).parent / "data" / "remesher_pairs.npz"

SHAPES = {"1d": (24,), "2d": (12, 12)}

PAIRS = [("mp4", limiter, False) for limiter in LIMITERS] + [
    ("bspline4", "none", False),
    ("mp4", "positive_polar", True),
    ("mp4", "bounded_mapped", True),
]
"""(kernel, limiter, split_by_flux): every limiter with M'4, the plain B-spline, and the polar grids' split."""


def _inputs(shape):
    """(lam, conserved, extra, volumes, particle volumes): displacements, admissible extensive states (m, m u, m E)
    with jumps, two extra fields, cell volumes growing along axis 0 (as on a polar or radial grid), and the
    particles' own volumes, compressed or expanded by up to a half."""
    rng = np.random.default_rng(sum(shape))
    d = len(shape)
    lam = rng.uniform(-0.9, 0.9, (d,) + shape)
    vol = np.broadcast_to((0.5 + np.arange(shape[0], dtype=float)).reshape((-1,) + (1,) * (d - 1)), shape)
    rho = np.where(rng.uniform(size=shape) < 0.5, 1.0, 10.0 ** rng.uniform(-4.0, 0.0, shape))
    p = 10.0 ** rng.uniform(-5.0, 1.0, shape)
    u = rng.normal(size=(d,) + shape) * 2.0
    m = rho * vol
    ener = vol * (p / 0.4 + 0.5 * rho * np.sum(u**2, axis=0))
    conserved = np.concatenate([m[None], m * u, ener[None]])
    extra = rng.normal(size=(2,) + shape)
    particle_vol = vol * rng.uniform(0.5, 1.5, shape)
    return lam, conserved, extra, np.array(vol), particle_vol


def _key(kernel, limiter, split, dim):
    return f"{kernel}-{limiter}{'-split' if split else ''}-{dim}"


@functools.cache
def _remeshed(kernel, limiter, split, dim):
    remesher = make_remesher(kernel, limiter)
    if split:
        remesher = dataclasses.replace(remesher, split_by_flux=True)
    lam, conserved, extra, vol, particle_vol = (jnp.asarray(a) for a in _inputs(SHAPES[dim]))
    out, out_extra = remesher.remesh_conserved(
        lam, conserved, len(SHAPES[dim]), extra, volumes=vol, particle_volumes=particle_vol
    )
    return np.asarray(out), np.asarray(out_extra)


CASES = [pytest.param(*pair, dim, id=_key(*pair, dim)) for pair in PAIRS for dim in SHAPES]


@pytest.mark.parametrize("kernel, limiter, split, dim", CASES)
def test_pairs_remesh_as_stored(kernel, limiter, split, dim):
    """The pair's remeshed conserved and extra arrays equal the stored ones to round-off (the arithmetic is the
    same; 1e-13 relative to each field's largest value allows XLA to reorder a sum, nothing more)."""
    stored = np.load(DATA)
    key = _key(kernel, limiter, split, dim)
    out, extra = _remeshed(kernel, limiter, split, dim)
    for got, want in ((out, stored[key]), (extra, stored[key + "-extra"])):
        scale = np.max(np.abs(want), axis=tuple(range(1, want.ndim)), keepdims=True)
        np.testing.assert_allclose(got / scale, want / scale, rtol=0.0, atol=1e-13)


@pytest.mark.parametrize("dim", SHAPES)
def test_limiters_act_on_the_inputs(dim):
    """The inputs are hard enough that every positive limiter departs from plain M'4 (else the stored values
    would check M'4 alone)."""
    plain, _ = _remeshed("mp4", "none", False, dim)
    for limiter in LIMITERS:
        if limiter != "none":
            assert np.max(np.abs(_remeshed("mp4", limiter, False, dim)[0] - plain)) > 1e-3 * np.max(np.abs(plain))


def test_the_b_spline_limited_toward_itself_is_the_b_spline_remesh():
    """The limiter's sharp kernel is the pair's kernel: the B-spline limited toward the B-spline base has zero
    antidiffusive fluxes, so it remeshes as the plain B-spline (to round-off: the sums are grouped differently)."""
    limited, extra = _remeshed("bspline4", "positive", False, "1d")
    plain, plain_extra = _remeshed("bspline4", "none", False, "1d")
    scale = np.max(np.abs(plain), axis=1, keepdims=True)
    np.testing.assert_allclose(limited / scale, plain / scale, rtol=0.0, atol=1e-14)
    np.testing.assert_array_equal(extra, plain_extra)


def test_legacy_names_map_to_registered_pairs():
    for kernel, limiter in LEGACY_KERNELS.values():
        assert kernel in KERNELS and limiter in LIMITERS


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_numpy_dtype_promotion", "strict")
    arrays = {}
    for pair in PAIRS:
        for dim in SHAPES:
            out, extra = _remeshed(*pair, dim)
            arrays[_key(*pair, dim)], arrays[_key(*pair, dim) + "-extra"] = out, extra
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {len(arrays)} arrays to {DATA}")
