"""Figures for issue 5 (gradients through whole runs, calibration): gradient checks, cost, calibration results.

Run: PYTHONPATH=. python -m pgamr_jax.bench.studies.gradients [--only cost,calibration]. Writes (updates)
benchmarks/results/gradients-<date>.json and prints each figure. Not a test: it measures, the tests assert
(tests/test_gradients.py, tests/test_calibrate.py).

1. Gradient check (float64): jax.grad of the density L1 w.r.t. (c_q, c_l, g1, g2, gamma) through full runs
   (calibrate_sod: 400 steps; calibrate_noh_radial: 1200 steps) against central differences at h = 1e-4,
   1e-5, 1e-6; forward mode (jax.jvp, one tangent per coefficient) against reverse mode.
2. Cost, 1200 steps of radial Noh: steady wall time of one value-and-gradient against the forward run (the
   production loop, and its checkpointed kind without gradient), interleaved rounds, minimum of each;
   memory as XLA's buffer assignment of each compiled program (temp + arguments + outputs) and as the peak RSS
   of a process that compiles and runs only that (/usr/bin/time -v); the XLA buffers of one step and its VJP.
3. Calibration: calibrate_noh_radial, calibrate_sod and calibrate_multi from the textbook start; the calibrated
   coefficients applied without retraining to noh_polar (2D, single level), errors before and after.
4. One value-and-gradient through noh_polar at full size, against its forward run.
5. Two levels: gradient check through 100 coarse steps of a radial hierarchy (ratio 8); the paper's run at the
   start, with the calibrated coefficients and with the preset's. 6. One polar step's VJP against the step, with the
   gather-form derivatives of remesh and interpolation and with JAX's own, in one process. 7. The paper's two-level
   run (calibrate_noh_paper, whole and cut to 20 coarse steps): one value-and-gradient against the forward.
"""

import argparse
import contextlib
import dataclasses
import datetime
import itertools
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from pgamr_jax import load_config, run  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.calibrate import problem_loss, run_calibration, value_and_jacfwd, with_values  # noqa: E402
from pgamr_jax.driver import Carry, advance  # noqa: E402
from pgamr_jax.gradients import sqrt_checkpoints  # noqa: E402
from pgamr_jax.remeshing import plain, positive  # noqa: E402
from pgamr_jax.runner import build  # noqa: E402
from pgamr_jax.xla_options import compile_lowered  # noqa: E402

NAMES = ("c_q", "c_l", "g1", "g2", "gamma")
TEXTBOOK = ["viscosity.c_q=1.0", "viscosity.c_l=0.5", "viscosity.g1=0.0", "viscosity.g2=0.0"]


def gradient_check(preset: str, overrides: list[str], names=NAMES, hs=(1e-4, 1e-5, 1e-6)) -> dict:
    problem = build(load_config(preset, overrides))
    loss = problem_loss(problem)
    v0 = {n: getattr(problem.params, n) for n in names}
    f = eqx.filter_jit(lambda v: loss(with_values(problem.params, v))[0])
    vg = eqx.filter_jit(jax.value_and_grad(lambda v: loss(with_values(problem.params, v))[0]))
    value, grad = vg(v0)
    zeros = {n: jnp.zeros_like(v) for n, v in v0.items()}
    forward = dataclasses.replace(loss, kind="lax")  # forward mode goes through the plain loop
    f_lax = eqx.filter_jit(lambda v: forward(with_values(problem.params, v))[0])
    jvp = eqx.filter_jit(lambda t: jax.jvp(f_lax, (v0,), (t,))[1])
    rows = {}
    for n in names:
        g = float(grad[n])
        row = {"grad": g}
        for h in hs:
            up, down = dict(v0), dict(v0)
            up[n], down[n] = v0[n] + h, v0[n] - h
            fd = (float(f(up)) - float(f(down))) / (2 * h)
            row[f"fd_rel_err_h{h:g}"] = abs(fd - g) / abs(g)
        t = dict(zeros)
        t[n] = jnp.ones_like(t[n])
        row["jvp_vs_vjp_rel"] = abs(float(jvp(t)) - g) / abs(g)
        rows[n] = row
        print(f"  {preset} {n}: grad {g:.6e}, " + ", ".join(f"{k} {v:.2e}" for k, v in row.items() if k != "grad"))
    return {
        "config": preset,
        "overrides": overrides,
        "steps": problem.time.fixed_steps(),
        "loss": float(value),
        "at": {n: float(v) for n, v in v0.items()},
        "params": rows,
        "max_fd_rel_err_h1e-05_viscosity": max(rows[n]["fd_rel_err_h1e-05"] for n in NAMES[:4] if n in rows),
        "max_jvp_vs_vjp_rel": max(r["jvp_vs_vjp_rel"] for r in rows.values()),
    }


def _programs(problem):
    """The compiled programs compared: production forward, differentiable forward, value-and-gradient."""
    n = problem.time.fixed_steps()
    carry0 = Carry.start(problem.initial)
    few = sqrt_checkpoints(n)
    per_step = problem_loss(problem)
    sparse = dataclasses.replace(per_step, checkpoints=few)
    return {
        "forward_production": jax.jit(lambda p: advance(problem.solver, p, carry0, problem.time)),
        "forward_checkpointed": jax.jit(lambda p: per_step(p)[0]),
        "value_and_grad_per_step": jax.jit(jax.value_and_grad(lambda p: per_step(p)[0])),
        f"value_and_grad_checkpoints_{few}": jax.jit(jax.value_and_grad(lambda p: sparse(p)[0])),
    }


def _interleaved_times(calls: dict, rounds: int, warm_each_round: bool = False) -> dict[str, list[float]]:
    """Wall times of each zero-argument call over `rounds` interleaved rounds, so that load from other processes
    hits all alike; `warm_each_round` runs each call once untimed before its timed run."""
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(rounds):
        for name, call in calls.items():
            if warm_each_round:
                jax.block_until_ready(call())
            tic = time.perf_counter()
            jax.block_until_ready(call())
            times[name].append(time.perf_counter() - tic)
    return times


def cost(rounds: int = 5) -> dict:
    problem = build(load_config("calibrate_noh_radial"))
    progs = {}
    out: dict = {"config": "calibrate_noh_radial", "steps": problem.time.fixed_steps(), "programs": {}}
    for name, fn in _programs(problem).items():
        compiled = fn.lower(problem.params).compile()
        m = compiled.memory_analysis()
        total = m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes
        out["programs"][name] = {"xla_temp_bytes": m.temp_size_in_bytes, "xla_total_bytes": total}
        progs[name] = compiled
        jax.block_until_ready(compiled(problem.params))
    times = _interleaved_times({name: lambda c=c: c(problem.params) for name, c in progs.items()}, rounds)
    for name in progs:
        out["programs"][name]["wall_s_min"] = min(times[name])
        out["programs"][name]["wall_s_all"] = times[name]
        out["programs"][name]["peak_rss_bytes"] = _peak_rss(name)
    fwd = out["programs"]["forward_production"]
    scan = out["programs"]["forward_checkpointed"]
    for name, p in out["programs"].items():
        p["time_ratio_to_production"] = p["wall_s_min"] / fwd["wall_s_min"]
        p["time_ratio_to_checkpointed"] = p["wall_s_min"] / scan["wall_s_min"]
        p["xla_memory_ratio_to_production"] = p["xla_total_bytes"] / fwd["xla_total_bytes"]
        p["rss_ratio_to_production"] = p["peak_rss_bytes"] / fwd["peak_rss_bytes"]
        print(
            f"  {name}: {p['wall_s_min']:.3f} s ({p['time_ratio_to_production']:.2f}x production, "
            f"{p['time_ratio_to_checkpointed']:.2f}x checkpointed), XLA {p['xla_total_bytes'] / 1e6:.2f} MB "
            f"({p['xla_memory_ratio_to_production']:.1f}x), peak RSS {p['peak_rss_bytes'] / 1e6:.0f} MB "
            f"({p['rss_ratio_to_production']:.2f}x)"
        )
    return out


def _peak_rss(program: str | dict) -> int:
    """Peak RSS (bytes) of a fresh process that compiles and runs one program once: a `_programs` name of the
    radial calibration, or {"paper": overrides, "program": name} of `_paper_programs`."""
    cmd = ["/usr/bin/time", "-v", sys.executable, __file__, "--rss-child", json.dumps(program)]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[3])}  # this checkout's package
    res = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    return int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", res.stderr).group(1)) * 1024


def _rss_child(spec: str) -> None:
    program = json.loads(spec)
    if isinstance(program, dict):
        problem, fns = _paper_programs(tuple(program["paper"]))
        compiled = _compiled_paper_program(program["program"], fns[program["program"]], problem.params)
        jax.block_until_ready(compiled(problem.params))
        return
    problem = build(load_config("calibrate_noh_radial"))
    jax.block_until_ready(_programs(problem)[program](problem.params))


def _summary_of(out_dir: Path) -> dict:
    return json.loads((out_dir / "summary.json").read_text())


def _polar(values: dict[str, float]) -> dict:
    cfg = load_config("noh_polar", [f"viscosity.{n}={v!r}" for n, v in values.items()])
    result = run(cfg)
    return {"values": values, "failure": result.failure, "errors": result.errors(), "wall_s": result.timings.wall_s}


def calibration() -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for preset in ("calibrate_noh_radial", "calibrate_sod", "calibrate_multi"):
            cfg = load_config(preset)
            report = run_calibration(cfg, Path(tmp) / preset, progress=False)
            print("  " + report)
            out[preset] = _summary_of(Path(tmp) / preset)
    start = out["calibrate_noh_radial"]["start"]["values"]
    out["noh_polar_transfer"] = {
        "start": _polar(start),
        "calibrated_noh_radial": _polar(out["calibrate_noh_radial"]["best"]["values"]),
        "calibrated_multi": _polar(out["calibrate_multi"]["best"]["values"]),
        "preset": _polar({"c_q": 0.5, "c_l": 0.0, "g1": 0.5, "g2": 2.0}),
    }
    for k, v in out["noh_polar_transfer"].items():
        print(f"  noh_polar {k}: {v['failure'] or v['errors']}")
    return out


def single_step_memory() -> dict:
    """XLA buffers of one step and of its VJP: the floor of any reverse-mode scheme that does not remat inside
    the step (the VJP needs the residuals of all stages at once; the forward frees them as it goes)."""
    problem = build(load_config("calibrate_noh_radial"))
    s0, dt = problem.initial, problem.time.dt

    def fwd(p, s):
        return problem.solver.step(p, s, 0.0, dt)[0]

    def vjp(p, s, ct):
        return jax.vjp(fwd, p, s)[1](ct)

    out = {}
    for name, fn, args in (("step", fwd, (problem.params, s0)), ("step_vjp", vjp, (problem.params, s0, s0))):
        m = jax.jit(fn).lower(*args).compile().memory_analysis()
        out[name] = {"xla_temp_bytes": m.temp_size_in_bytes}
    out["vjp_to_step_temp_ratio"] = out["step_vjp"]["xla_temp_bytes"] / out["step"]["xla_temp_bytes"]
    print(
        f"  one step: XLA temp {out['step']['xla_temp_bytes'] / 1e6:.2f} MB, its VJP "
        f"{out['step_vjp']['xla_temp_bytes'] / 1e6:.2f} MB ({out['vjp_to_step_temp_ratio']:.1f}x)"
    )
    return out


def polar_gradient() -> dict:
    """One value-and-gradient through noh_polar at full size (400 x 60, 1200 steps) against its forward."""
    problem = build(load_config("noh_polar"))
    progs = _programs(problem)
    out = {}
    for name in ("forward_production", "value_and_grad_per_step"):
        tic = time.perf_counter()
        compiled = progs[name].lower(problem.params).compile()
        compile_s = time.perf_counter() - tic
        tic = time.perf_counter()
        jax.block_until_ready(compiled(problem.params))
        out[name] = {"compile_s": compile_s, "wall_s": time.perf_counter() - tic}
        print(f"  noh_polar {name}: {out[name]['wall_s']:.1f} s (+ {compile_s:.1f} s compile)")
    out["time_ratio"] = out["value_and_grad_per_step"]["wall_s"] / out["forward_production"]["wall_s"]
    return out


def _paper_programs(overrides: tuple[str, ...], reverse: bool = True) -> tuple:
    """The paper run's problem and its compiled-to-be programs: production forward, reverse value-and-gradient
    (with `reverse`), forward-mode value-and-gradient."""
    problem = build(load_config("calibrate_noh_paper", list(overrides)))
    loss = problem_loss(problem, problem.cfg.calibrate.loss)
    tangents = problem_loss(problem, problem.cfg.calibrate.loss, derivatives="forward")
    names = problem.cfg.calibrate.params
    carry0 = Carry.start(problem.initial)

    def forward_mode(p):  # value and gradient in the calibrated coefficients, one tangent each
        value, _, grad = value_and_jacfwd(lambda v: tangents(with_values(p, v)), {n: getattr(p, n) for n in names})
        return value, grad

    fns = {
        "forward_production": jax.jit(lambda p: advance(problem.solver, p, carry0, problem.time)),
        "value_and_grad": jax.jit(jax.value_and_grad(lambda p: loss(p)[0])),
        "value_and_grad_forward_mode": jax.jit(forward_mode),
    }
    if not reverse:
        del fns["value_and_grad"]
    return problem, fns


def _compiled_paper_program(name: str, fn, params):
    """One of `_paper_programs` compiled as `pgamr run` and `pgamr calibrate` compile it: the reverse-mode
    value-and-gradient with XLA's defaults, the others with the run loop's options (`xla_options`)."""
    lowered = fn.lower(params)
    return lowered.compile() if name == "value_and_grad" else compile_lowered(lowered)


def paper_gradient(overrides: tuple[str, ...] = (), rounds: int = 2, reverse: bool = True, rss: bool = False) -> dict:
    """The paper's two-level run as `pgamr calibrate calibrate_noh_paper` differentiates it (150 coarse steps, fixed
    dt, every step a checkpoint): one value-and-gradient against the production forward, compiled and timed in one
    process (interleaved rounds, minimum of each), with XLA's buffer sizes of each program (and with `rss` the
    peak RSS of a fresh process that compiles and runs each once); forward mode too, and without `reverse` only
    the forward and forward mode."""
    problem, fns = _paper_programs(overrides, reverse)
    names = problem.cfg.calibrate.params
    out: dict = {"config": "calibrate_noh_paper", "overrides": list(overrides), "programs": {}}
    compiled = {}
    for name, fn in fns.items():
        tic = time.perf_counter()
        compiled[name] = _compiled_paper_program(name, fn, problem.params)
        m = compiled[name].memory_analysis()
        out["programs"][name] = {
            "compile_s": time.perf_counter() - tic,
            "xla_total_bytes": m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes,
        }
        jax.block_until_ready(compiled[name](problem.params))
    times = _interleaved_times({name: lambda c=c: c(problem.params) for name, c in compiled.items()}, rounds)
    for name, row in out["programs"].items():
        row["wall_s_min"] = min(times[name])
    if rss:
        for name, row in out["programs"].items():
            row["peak_rss_bytes"] = _peak_rss({"paper": list(overrides), "program": name})
    fwd, fm = out["programs"]["forward_production"], out["programs"]["value_and_grad_forward_mode"]
    out["forward_mode_time_ratio"] = fm["wall_s_min"] / fwd["wall_s_min"]
    out["forward_mode_xla_memory_ratio"] = fm["xla_total_bytes"] / fwd["xla_total_bytes"]
    if rss:
        out["forward_mode_rss_ratio"] = fm["peak_rss_bytes"] / fwd["peak_rss_bytes"]
    summary = (
        f"  calibrate_noh_paper {' '.join(overrides)}: forward {fwd['wall_s_min']:.2f} s (compile "
        f"{fwd['compile_s']:.0f} s); forward mode {fm['wall_s_min']:.2f} s (compile {fm['compile_s']:.0f} s): "
        f"{out['forward_mode_time_ratio']:.1f}x, XLA buffers {out['forward_mode_xla_memory_ratio']:.1f}x"
        + (f", peak RSS {out['forward_mode_rss_ratio']:.2f}x" if rss else "")
    )
    if not reverse:
        print(summary)
        return out
    vg = out["programs"]["value_and_grad"]
    out["time_ratio"] = vg["wall_s_min"] / fwd["wall_s_min"]
    out["xla_memory_ratio"] = vg["xla_total_bytes"] / fwd["xla_total_bytes"]
    rev_grad = compiled["value_and_grad"](problem.params)[1]
    fm_grad = compiled["value_and_grad_forward_mode"](problem.params)[1]
    out["forward_vs_reverse_rel"] = {
        n: abs(float(fm_grad[n]) - float(getattr(rev_grad, n))) / abs(float(getattr(rev_grad, n))) for n in names
    }
    print(
        f"{summary}; reverse {vg['wall_s_min']:.2f} s (compile {vg['compile_s']:.0f} s): {out['time_ratio']:.1f}x, "
        f"XLA buffers {out['xla_memory_ratio']:.1f}x"
    )
    return out


def two_level() -> dict:
    """Two levels. Gradients through the hierarchy on radial Noh (coarse dr = 1/50, a fine block r < 0.4 at ratio 8
    in r and t, as the paper's; 100 coarse steps, 800 fine sub-steps) against central differences and forward
    mode. Then the paper's run (noh_paper, polar, 150 coarse steps; exact solution: the warm one, p0 = 1e-3) at
    the textbook start, with the coefficients calibrated on radial Noh (not retrained), and with the preset's.
    (Gradients through the polar hierarchy are not measured here: see `polar_step_vjp` for the cost of a polar step's
    VJP against its forward.)"""
    radial = ["grid.n=[50]", "time.dt=0.004", "time.t_end=0.4", "refinement={ratio = 8, extent = [0.4]}"]
    out = {"gradient_check": gradient_check("calibrate_noh_radial", radial, NAMES[:4], (1e-5,))}
    cal = _calibrated_noh_radial()
    start = {"c_q": 1.0, "c_l": 0.5, "g1": 0.0, "g2": 0.0}
    for label, values in (
        ("start", start),
        ("calibrated_noh_radial", cal),
        ("preset", {"c_q": 0.5, "c_l": 0.0, "g1": 0.5, "g2": 2.0}),
    ):
        result = run(load_config("noh_paper", [f"viscosity.{n}={v!r}" for n, v in values.items()]))
        out[label] = {"values": values, "failure": result.failure, "errors": result.errors()}
        print(f"  noh_paper {label}: {result.failure or result.errors()}")
    return out


@contextlib.contextmanager
def _automatic_remesh_derivatives():
    """Trace remesh, interpolation and the positive limiter's shifted sums with JAX's own derivatives of their
    stencil sums (the code before their gather-form derivatives), for a comparison in one process."""

    def raw(kernel):
        def remesh(lam, q):
            return plain.symmetric_sum(plain._terms(kernel, plain.kernel_weights(kernel, lam), q, +1))

        def interpolate(lam, f):
            return plain.symmetric_sum(plain._terms(kernel, plain.kernel_weights(kernel, lam), f, -1))

        return remesh, interpolate

    def raw_shifted_sum(weights, starts, q, combine):
        ndim = len(weights)
        terms = {}
        for key in itertools.product(*[range(s, s + w.shape[0]) for s, w in zip(starts, weights, strict=True)]):
            w = None
            for b in range(ndim):
                wb = weights[b][key[b] - starts[b]]
                w = wb if w is None else w * wb
            terms[key] = plain.shift(w * q, key, q.ndim - ndim)
        return combine(terms)

    saved = plain._gathered, positive.shifted_sum
    plain._gathered, positive.shifted_sum = raw, raw_shifted_sum
    try:
        yield
    finally:
        plain._gathered, positive.shifted_sum = saved


def polar_step_vjp(limiters=("positive_polar", "none"), n=(100, 30), rounds: int = 5) -> dict:
    """Why gradients through polar runs are expensive: one step's VJP against the step (noh_polar at 100 x 30),
    with the gather-form derivatives of remesh and interpolation and with JAX's own ("automatic"), compiled and
    timed in one process (interleaved rounds, minimum of each); compile time and XLA's flop count of each."""
    out = {}
    for limiter in limiters:
        problem = build(
            load_config("noh_polar", [f"grid.n=[{n[0]}]", f"grid.n_theta={n[1]}", f"numerics.limiter={limiter}"])
        )
        s0, dt = problem.initial, problem.time.dt

        def fwd(p, s, problem=problem, dt=dt):
            return problem.solver.step(p, s, 0.0, dt)[0]

        programs = {}
        for variant in ("gather", "automatic"):
            with _automatic_remesh_derivatives() if variant == "automatic" else contextlib.nullcontext():
                for name, fn, args in (
                    ("step", fwd, (problem.params, s0)),
                    ("vjp", lambda p, s, ct, fwd=fwd: jax.vjp(fwd, p, s)[1](ct), (problem.params, s0, s0)),
                ):
                    tic = time.perf_counter()
                    compiled = jax.jit(fn).lower(*args).compile()
                    compile_s = time.perf_counter() - tic
                    programs[f"{variant}_{name}"] = (compiled, args, compile_s)
        calls = {k: (lambda c=compiled, a=args: c(*a)) for k, (compiled, args, _) in programs.items()}
        times = _interleaved_times(calls, rounds, warm_each_round=True)
        row = {}
        for k, (compiled, _, compile_s) in programs.items():
            row[k] = {
                "wall_s_min": min(times[k]),
                "compile_s": compile_s,
                "flops": compiled.cost_analysis().get("flops"),
            }
        for variant in ("gather", "automatic"):
            row[f"{variant}_ratio"] = row[f"{variant}_vjp"]["wall_s_min"] / row[f"{variant}_step"]["wall_s_min"]
        out[limiter] = row
        print(
            f"  polar step VJP ({limiter}): "
            + ", ".join(
                f"{k} {v['wall_s_min'] * 1e3:.1f} ms (compile {v['compile_s']:.0f} s)"
                for k, v in row.items()
                if isinstance(v, dict)
            )
            + f"; ratios gather {row['gather_ratio']:.1f}x, automatic {row['automatic_ratio']:.1f}x"
        )
    return out


def _calibrated_noh_radial() -> dict[str, float]:
    """The best coefficients of the calibrate_noh_radial run recorded in today's results."""
    path = RESULTS / f"gradients-{datetime.date.today().isoformat()}.json"
    return json.loads(path.read_text())["calibration"]["calibrate_noh_radial"]["best"]["values"]


SECTIONS = {
    "gradient_check": lambda: [
        gradient_check("calibrate_sod", []),
        gradient_check("calibrate_sod", ["viscosity.c_l=0.0"]),
        gradient_check("calibrate_noh_radial", []),
    ],
    "cost": cost,
    "single_step_memory": single_step_memory,
    "calibration": calibration,
    "polar_gradient": polar_gradient,
    "two_level": two_level,
    "polar_step_vjp": polar_step_vjp,
    "paper_gradient": paper_gradient,
    "paper_gradient_20_steps": lambda: paper_gradient(("time.t_end=0.08",)),
    "paper_gradient_forward_mode": lambda: paper_gradient(rounds=1, reverse=False, rss=True),
}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections (default: all)")
    ap.add_argument("--rss-child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rss_child:
        _rss_child(args.rss_child)
        return 0
    path = RESULTS / f"gradients-{datetime.date.today().isoformat()}.json"
    meta = {
        "machine": platform.node(),
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
        "command": "PYTHONPATH=. python -m pgamr_jax.bench.studies.gradients [--only SECTIONS]",
        "package": str(Path(__import__("pgamr_jax").__file__).parent),
    }
    for name in args.only.split(","):
        print(name)
        tic = time.perf_counter()
        result = SECTIONS[name]()
        out: dict = json.loads(path.read_text()) if path.exists() else {}  # re-read: other sections may have run
        out.update(meta)
        out[name] = result
        out.setdefault("measured_at", {})[name] = datetime.datetime.now().isoformat(timespec="seconds")
        out.setdefault("section_wall_s", {})[name] = time.perf_counter() - tic
        path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
