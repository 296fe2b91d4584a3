"""The run's compiler options: CPU compiles with XLA's elemental fusion emitters, and an option that this XLA does
not know is dropped instead of failing the run."""

import jax
import jax.numpy as jnp
import pytest

from pgamr_jax import xla_options


def _lowered():
    return jax.jit(lambda x: jnp.sin(x) * 2.0 + x).lower(jnp.linspace(0.0, 1.0, 8))


def test_cpu_uses_the_elemental_emitters():
    assert xla_options.for_platform("cpu") == {"xla_cpu_use_fusion_emitters": False}
    assert xla_options.for_platform("gpu") == {}


def test_known_options_compile_to_the_same_values():
    x = jnp.linspace(0.0, 1.0, 8)
    with_options = xla_options.compile_lowered(_lowered())(x)
    default = _lowered().compile()(x)
    assert jnp.max(jnp.abs(with_options - default)) <= 1e-15


def test_an_unknown_option_is_dropped(monkeypatch):
    platform = jax.default_backend()
    known = xla_options.for_platform(platform)
    monkeypatch.setitem(xla_options.OPTIONS, platform, {**known, "xla_no_such_option_pgamr": True})
    seen = []
    lowered = _lowered()
    real = lowered.compile

    def spy(compiler_options=None):
        seen.append(dict(compiler_options or {}))
        return real(compiler_options=compiler_options)

    monkeypatch.setattr(lowered, "compile", spy)
    compiled = xla_options.compile_lowered(lowered)
    assert compiled(jnp.ones(8)).shape == (8,)
    assert seen[0] == {**known, "xla_no_such_option_pgamr": True}
    assert seen[-1] == known  # retried with the known options kept


def test_other_errors_are_raised(monkeypatch):
    lowered = _lowered()

    def broken(compiler_options=None):
        raise RuntimeError("out of memory")

    monkeypatch.setattr(lowered, "compile", broken)
    with pytest.raises(RuntimeError, match="out of memory"):
        xla_options.compile_lowered(lowered, "cpu")


def test_known_options_drop_what_this_xla_does_not_know(monkeypatch):
    platform = jax.default_backend()
    known = xla_options.for_platform(platform)
    monkeypatch.setitem(xla_options.OPTIONS, platform, {**known, "xla_no_such_option_pgamr": True})
    assert xla_options.known_options() == known


def test_filter_jit_compiles_with_the_known_options_at_its_first_call(monkeypatch):
    """The calibration's forward programs: `eqx.filter_jit` with the known options, resolved when first called
    (not when the module is imported), giving the default compile's values to round-off."""
    seen = []
    real = xla_options.eqx.filter_jit

    def spy(fun, **kwargs):
        seen.append(kwargs)
        return real(fun, **kwargs)

    monkeypatch.setattr(xla_options.eqx, "filter_jit", spy)
    fn = xla_options.filter_jit(lambda x: jnp.sin(x) * 2.0 + x)
    assert seen == []
    x = jnp.linspace(0.0, 1.0, 8)
    assert jnp.max(jnp.abs(fn(x) - (jnp.sin(x) * 2.0 + x))) <= 1e-15
    fn(x + 1.0)
    assert seen == [{"compiler_options": xla_options.known_options() or None}]
