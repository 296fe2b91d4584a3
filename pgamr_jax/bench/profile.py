"""Where a step's time goes: the XLA ops of one compiled step, timed by the jax profiler and attributed to the
sub-steps of the method (ghost fill, remesh, limiter, interpolation, finite differences, ...).

Each op of the compiled step carries the Python stack that created its root instruction; the innermost
function of that stack found in `SUBSTEPS` names the op's sub-step. With `--vjp` the program profiled is the
step's vector-Jacobian product (the recomputed forward and the transposed ops, which keep the stack of the forward
op they transpose), so the backward pass is attributed to the same sub-steps; with `--jvp K` it is the step's JVP
with K tangents of the coefficients and the state, batched as `jax.jacfwd` batches them (forward-mode calibration
carries one per coefficient). A fusion that mixes sub-steps is counted
under its root's. Times are summed over the threads of XLA's CPU runtime, so on a machine shared with other
work they add up to more than the step's wall time would be alone; the shares are what the profile is for.

    python -m pgamr_jax.bench.profile [PRESET] [--n 512] [--steps 3] [--set KEY=VALUE ...] [--f32] [--vjp | --jvp K]
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import re
import tempfile
import time

from ..xla_options import compile_lowered

SUBSTEPS: dict[str, str] = {
    "fill_ghosts": "ghost fill",
    "_image_sources": "ghost fill",
    "positive_remesh": "limiter",
    "admissible_fraction": "limiter",
    "_fluxes": "limiter",
    "_weights": "kernel weights",
    "kernel_weights": "kernel weights",
    "interpolate": "interpolation",
    "remesh": "remesh",
    "remesh_conserved": "remesh",
    "gradient": "finite differences",
    "divergence": "finite differences",
    "diffusion": "finite differences",
    "filter_sources": "polar filters",
    "filter_state": "polar filters",
    "viscosity": "EOS and viscosity",
    "heat_conductivity": "EOS and viscosity",
    "pressure": "EOS and viscosity",
    "sound_speed": "EOS and viscosity",
    "logical_displacement": "push and stage sums",
    "_combine": "push and stage sums",
    "_combine_stacked": "push and stage sums",
    "_track": "diagnostics",
    "padded_fields": "ghost fill",
    "remesh_particles": "remesh",
    "stage_fields": "ghost fill",
    "rates": "rates (other)",
    "hyperviscous_rates": "hyperviscosity",
    "_hyperviscous": "hyperviscosity",
    "hyperviscosity": "hyperviscosity",
    "repair_particles": "particle repair",
    "_repair": "particle repair",
    "corrected": "volume defect",
    "computed_apart": "computed apart (cond)",
    "guarded_step": "guard",
    "_first_bad": "guard",
    "step": "step (other)",
}
"""Innermost function name -> sub-step (first match walking out from the op's own frame)."""


def _tables(hlo: str) -> tuple[dict[int, str], dict[int, int]]:
    """stack_frame_id -> [function names, innermost first] from the tables at the top of compiled HLO text."""

    def section(name: str) -> str:
        m = re.search(rf"^{name}\n(.*?)(?:\n\n|\n[A-Z][A-Za-z]+\n)", hlo, re.S | re.M)
        return m.group(1) if m else ""

    functions = {int(i): n for i, n in re.findall(r"^(\d+) \"(.*)\"$", section("FunctionNames"), re.M)}
    loc_re = r"^(\d+) \{file_name_id=\d+ function_name_id=(\d+)"
    locations = {int(i): int(f) for i, f in re.findall(loc_re, section("FileLocations"), re.M)}
    frame_re = r"^(\d+) \{file_location_id=(\d+)(?: parent_frame_id=(\d+))?"
    frames = {}
    for i, loc, parent in re.findall(frame_re, section("StackFrames"), re.M):
        frames[int(i)] = (int(loc), int(parent) - 1 if parent else 0)  # the text's parent ids are off by one
    chains: dict[int, list[str]] = {}
    for fid in frames:
        names, cur, seen = [], fid, set()
        while cur in frames and cur not in seen:
            seen.add(cur)
            loc, parent = frames[cur]
            names.append(functions.get(locations.get(loc, 0), "?"))
            cur = parent
        chains[fid] = names
    return chains, frames


def classify(chain: list[str]) -> str:
    """The sub-step of an op from its stack (innermost first)."""
    for name in chain:
        short = name.split(".<locals>", 1)[0].rsplit(".", 1)[-1]
        if short in SUBSTEPS:
            return SUBSTEPS[short]
    return "other"


def op_substeps(hlo: str) -> dict[str, str]:
    """Name of every instruction of the entry computation -> sub-step."""
    chains, _ = _tables(hlo)
    entry = hlo[hlo.index("ENTRY") :]
    out = {}
    for name, frame in re.findall(r"^\s*(?:ROOT )?%(\S+) = .*?stack_frame_id=(\d+)", entry, re.M):
        out[name] = classify(chains.get(int(frame), []))
    return out


def profile_step(step, args: tuple, steps: int = 3) -> dict:
    """Run a jitted one-step function `steps` times under the profiler; ms per step by sub-step and by op. It is
    compiled as a run's loop is (`xla_options`)."""
    import jax

    compiled = compile_lowered(step.lower(*args))
    names = op_substeps(compiled.as_text())
    state = jax.block_until_ready(compiled(*args))
    tic = time.perf_counter()
    cpu = time.process_time()
    for _ in range(steps):
        jax.block_until_ready(compiled(*args))
    wall = (time.perf_counter() - tic) / steps
    cpu = (time.process_time() - cpu) / steps
    del state
    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp):
            for _ in range(steps):
                jax.block_until_ready(compiled(*args))
        data = jax.profiler.ProfileData.from_file(glob.glob(f"{tmp}/**/*.xplane.pb", recursive=True)[0])
    by_op: collections.Counter = collections.Counter()
    for plane in data.planes:
        for line in plane.lines:
            if "XLA" not in line.name:
                continue
            for ev in line.events:
                if ev.name in names:
                    by_op[ev.name] += ev.duration_ns
    by_sub: collections.Counter = collections.Counter()
    for op, ns in by_op.items():
        by_sub[names[op]] += ns
    scale = 1e-6 / steps
    return {
        "wall_ms_per_step": wall * 1e3,
        "cpu_ms_per_step": cpu * 1e3,
        "op_ms_per_step": sum(by_op.values()) * scale,
        "substeps_ms": {k: v * scale for k, v in by_sub.most_common()},
        "top_ops_ms": {f"{k} [{names[k]}]": v * scale for k, v in by_op.most_common(15)},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pgamr_jax.bench.profile", description=__doc__.split("\n\n")[0])
    ap.add_argument("preset", nargs="?", default="isentropic_vortex")
    ap.add_argument("--n", type=int, default=512, help="cells per axis (radial count on polar grids)")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--f32", action="store_true", help="float32 instead of float64")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--vjp", action="store_true", help="profile the step's VJP (cotangent: the state) instead")
    ap.add_argument("--jvp", type=int, default=0, metavar="K", help="profile the step's JVP with K tangents instead")
    args = ap.parse_args(argv)
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", not args.f32)
    from ..config import load_config
    from ..runner import build

    precision = f"precision.x64={'false' if args.f32 else 'true'}"
    dims = 2 if load_config(args.preset, args.overrides).grid.geometry == "cartesian2d" else 1
    cfg = load_config(args.preset, [precision, f"grid.n={[args.n] * dims}"] + args.overrides)
    problem = build(cfg)
    solver = problem.solver
    dt = cfg.time.dt if cfg.time.dt is not None else 1e-3

    def forward(params, state):
        return solver.step(params, state, 0.0, dt)[0]

    if args.vjp:
        step = jax.jit(lambda params, state, ct: jax.vjp(forward, params, state)[1](ct))
        call = (problem.params, problem.initial, problem.initial)
    elif args.jvp:
        tangents = jax.tree.map(lambda x: jnp.stack([x] * args.jvp), (problem.params, problem.initial))

        def batched(params, state, tangents):
            return jax.vmap(lambda t: jax.jvp(forward, (params, state), t)[1])(tangents)

        step, call = jax.jit(batched), (problem.params, problem.initial, tangents)
    else:
        step, call = jax.jit(forward), (problem.params, problem.initial)
    out = profile_step(step, call, args.steps)
    precision = "float32" if args.f32 else "float64"
    out = {"preset": args.preset, "n": args.n, "precision": precision, "vjp": args.vjp, "jvp": args.jvp, **out}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
