"""Regression against committed golden snapshots (tests/golden/*.h5): each small run must give the stored final
state. The tolerance is 1e-10 of each array's largest value: a change of JAX or XLA reorders sums at round-off
(1e-16 an operation, over a few tens of steps), while any change to the numerics moves these fields by far more.
A change that moves them on purpose regenerates the files (`python tests/golden/cases.py`) and says so."""

import numpy as np
import pytest
from golden.cases import CASES, HERE, run_case

from pgamr_jax import io

RTOL = 1e-10


@pytest.mark.parametrize("name", list(CASES))
def test_run_reproduces_its_golden_snapshot(name):
    golden = io.read_snapshot(HERE / f"{name}.h5")
    result = run_case(name)
    assert result.failure is None
    assert result.steps == golden.step and result.time == pytest.approx(golden.time, rel=1e-14)
    fresh = result.level_data()
    assert len(fresh) == len(golden.levels)
    for k, (new, old) in enumerate(zip(fresh, golden.levels, strict=True)):
        assert new.geometry == old.geometry
        np.testing.assert_array_equal(new.owned, old.owned)
        for q in ("rho", "mom", "ener"):
            a, b = np.asarray(new.conserved[q]), np.asarray(old.conserved[q])
            scale = np.max(np.abs(b))
            assert np.max(np.abs(a - b)) <= RTOL * scale, f"level{k} {q}"
        for q in ("p", "e", "volume"):
            a, b = getattr(new, q), getattr(old, q)
            assert np.max(np.abs(a - b)) <= RTOL * np.max(np.abs(b)), f"level{k} {q}"
