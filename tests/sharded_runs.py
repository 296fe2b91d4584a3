"""Runs each case on one device and on 4 virtual CPU devices and prints the largest relative differences (JSON).

Not a test module: `test_sharding.py` runs it in a fresh process, because the device count must be set
(XLA_FLAGS=--xla_force_host_platform_device_count=4) before jax starts, and the test session's jax has started.
"""

import json
import sys

import jax
import numpy as np

from pgamr_jax import load_config, run, set_precision

CASES = {
    # periodic in x (the halo wraps around), cfl steps (the dt is a reduction over the slabs)
    "cartesian2d": ("isentropic_vortex", ["grid.n=[32, 32]", "time.t_end=0.3"]),
    # the fold through the origin and the pole filter on the first slab, the exact inflow on the last
    "noh_polar": ("noh_polar", ["grid.n=[64]", "time.t_end=0.005"]),
    # two levels: the fine block's 160 rings cut into slabs, the coarse level replicated
    "two_level_radial": (
        "noh_radial",
        ["grid.n=[50]", "refinement.ratio=8", "refinement.extent=[0.4]", "time.dt=0.004", "time.t_end=0.04"],
    ),
    # outflow on both ends, float32
    "sod_float32": ("sod", ["grid.n=[64]", "time.t_end=0.05", "precision.x64=false"]),
}


def compare(name: str, overrides: list[str], devices: int) -> dict:
    out = {}
    results = []
    for n in (1, devices):
        cfg = load_config(name, [*overrides, f"parallel.devices={n}"])
        set_precision(cfg)
        results.append(run(cfg))
    one, many = results
    out["failure"] = [one.failure, many.failure]
    out["steps"] = [one.steps, many.steps]
    out["time"] = [one.time, many.time]
    out["heat_flux_capped_steps"] = [r.carry.heat_flux_capped_steps.tolist() for r in results]
    finest = many.states[-1]
    out["spec"] = str(finest.rho.sharding.spec)
    out["devices_used"] = len(finest.rho.sharding.device_set)
    out["dtype"] = str(finest.rho.dtype)
    diffs = {}
    for level, (s1, sn) in enumerate(zip(one.states, many.states, strict=True)):
        for field in ("rho", "mom", "ener"):
            a, b = np.asarray(getattr(s1, field)), np.asarray(getattr(sn, field))
            key = field if len(one.states) == 1 else f"level{level}.{field}"
            diffs[key] = float(np.max(np.abs(a - b)) / np.max(np.abs(a)))
    out["rel_diff"] = diffs
    out["errors"] = [one.errors(), many.errors()]
    return out


if __name__ == "__main__":
    devices = len(jax.devices())
    names = sys.argv[1:] or list(CASES)
    print(json.dumps({c: compare(*CASES[c], devices) for c in names}))
