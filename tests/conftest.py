"""Strict test settings: float64 on, strict dtype promotion (no silent upcasts), warnings are errors; no
persistent compile cache."""

import contextlib
import os

import jax
import pytest

# The command line keeps compiled programs on disk (`pgamr_jax.compile_cache`); tests run it in-process and by
# subprocess, and must neither write the user's cache nor load from it (test_compile_cache.py turns it on).
os.environ["PGAMR_COMPILE_CACHE"] = "off"
os.environ.pop("JAX_COMPILATION_CACHE_DIR", None)

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")


@pytest.fixture
def x64():
    """Tests that toggle precision restore it afterwards."""
    yield
    jax.config.update("jax_enable_x64", True)


BACKEND_COMPILE = "/jax/core/compile/backend_compile_duration"


@contextlib.contextmanager
def _count_compilations():
    count = [0]

    def listener(event, duration, **kwargs):
        if event == BACKEND_COMPILE:
            count[0] += 1

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield count
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


@pytest.fixture
def compilations():
    """Count backend compilations inside a block: `with compilations() as n: ...; n[0]`."""
    return _count_compilations
