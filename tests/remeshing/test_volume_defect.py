"""The conservative volume-defect correction (`volume_defect.py`) on its own: exact for uniform states,
conservative up to the flux through the outer face, and for fields of r only the radial (1D) correction."""

import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.remeshing.volume_defect import corrected

G = 3
N_R, N_T = 12, 8


def _fields(rng, n_theta=N_T, radial_only=False):
    """Random positive stacked (m, m u_x, m u_y, m E) and volumes on a padded (r, theta) grid; the remeshed
    volume is the cell volume with a random defect of up to 5 %."""
    shape = (N_R + 2 * G, 1 if radial_only else n_theta + 2 * G)
    vol = np.broadcast_to((np.abs(np.arange(-G, N_R + G) + 0.5))[:, None], shape).copy()
    vol_r = vol * (1.0 + 0.05 * rng.uniform(-1, 1, shape))
    dens = rng.uniform(0.5, 2.0, (4,) + shape)
    if radial_only:
        vol, vol_r, dens = (np.repeat(a, n_theta + 2 * G, axis=-1) for a in (vol, vol_r, dens))
    return jnp.asarray(dens * vol_r), jnp.asarray(vol_r), jnp.asarray(vol)


def _interior(a):
    return np.asarray(a)[..., G:-G, G:-G]


def test_a_uniform_state_gets_the_cell_volumes_content():
    """Q = q V^r with q uniform becomes q V on every interior node (to round-off), whatever the defect."""
    rng = np.random.default_rng(1)
    _, vol_r, vol = _fields(rng)
    q = jnp.asarray([1.3, -0.2, 0.7, 2.5])[:, None, None]
    out = _interior(corrected(q * vol_r, vol_r, vol, G))
    np.testing.assert_allclose(out, np.asarray(q) * _interior(vol), rtol=1e-13, atol=0)


def test_the_correction_moves_content_between_nodes_and_out_through_the_outer_face_only():
    """The interior totals change by minus what crosses the outer face: the whole grid's defect split equally
    over the columns, carried with the density Q / V^r of its donor (the last row if it leaves, else the first
    outer ghost row); nothing crosses r = 0."""
    rng = np.random.default_rng(2)
    cons, vol_r, vol = _fields(rng)
    out = corrected(cons, vol_r, vol, G)
    change = _interior(out).sum(axis=(1, 2)) - _interior(cons).sum(axis=(1, 2))
    defect = float(np.sum(_interior(vol_r) - _interior(vol)))
    row = G + N_R - 1 if defect > 0 else G + N_R
    dens = np.asarray(cons)[:, row, G:-G] / np.asarray(vol_r)[row, G:-G]
    outflow = defect / N_T * dens.sum(axis=1)
    assert abs(defect) > 1e-3
    np.testing.assert_allclose(change, -outflow, rtol=1e-12, atol=1e-13)


def test_the_ghost_nodes_are_left_as_they_came():
    rng = np.random.default_rng(3)
    cons, vol_r, vol = _fields(rng)
    out = np.asarray(corrected(cons, vol_r, vol, G))
    inner = np.zeros(out.shape[1:], bool)
    inner[G:-G, G:-G] = True
    np.testing.assert_array_equal(out[:, ~inner], np.asarray(cons)[:, ~inner])


@pytest.mark.parametrize("seed", [4, 5])
def test_fields_of_r_only_get_the_radial_correction(seed):
    """A theta-independent grid has no angular residual: every column is the 1D (radial1d) correction of it."""
    rng = np.random.default_rng(seed)
    cons, vol_r, vol = _fields(rng, radial_only=True)
    two_d = np.asarray(corrected(cons, vol_r, vol, G))
    one_d = np.asarray(corrected(cons[:, :, G], vol_r[:, G], vol[:, G], G))
    for j in range(G, G + N_T):
        np.testing.assert_allclose(two_d[:, :, j], one_d, rtol=1e-14, atol=1e-15)


def test_the_first_rows_of_a_slab_take_the_defect_of_the_rows_before():
    """With `preceding`, the face below the first row carries the defect of the rows before (a slab of a
    decomposed grid): the slab's rows then get what the whole grid's rows get."""
    rng = np.random.default_rng(6)
    cons, vol_r, vol = _fields(rng)
    whole = np.asarray(corrected(cons, vol_r, vol, G))
    cut = 5  # the slab holds rows cut .. N_R - 1, padded by G
    rows = slice(cut, N_R + 2 * G)
    before = float(np.sum(_interior(vol_r)[:cut] - _interior(vol)[:cut]))
    slab = np.asarray(corrected(cons[:, rows], vol_r[rows], vol[rows], G, preceding=lambda total: jnp.asarray(before)))
    np.testing.assert_allclose(slab[:, G:-G, G:-G], whole[:, G + cut : -G, G:-G], rtol=1e-13, atol=1e-14)
