"""Gradient-based calibration of the viscosity and heat-flux coefficients through whole runs.

The objective is a weighted sum of run losses (`gradients.RunLoss`: the density L1 of a run against a fixed
target), all sharing the calibrated coefficients. The target is the exact solution at t_end, or, for a scene
without one (``loss = "reference"``), a reference run of the same code, typically on a finer grid: it is run once
by the production loop (not differentiated), its density is averaged onto each level's cells (the fine cells
inside a coarse cell, weighted by their volumes: exact and mass-conserving when the grids nest, so the spacing
ratio must be an integer and the domain, geometry and t_end the same), and the loss is the volume-weighted L1 of
density against that average (`reference_target`). The optimiser (optax) works on unconstrained variables z:
a coefficient is softplus(z) (gamma: 1 + softplus(z)), smooth and positive, so no step can make it negative.
Softplus never reaches 0, so a start at 0 (the textbook g1 = g2 = 0) begins at `floor` instead. Each iteration
is one compiled value-and-gradient of the whole objective; an iteration whose runs fail (the guard fired) is
rejected: the variables go back and the step is halved.

The module is longer than most because it holds the whole `pgamr calibrate` workflow (objective, reference target,
optimiser loop, outputs), each part used only by the next.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import xla_options
from .config import CalibrateConfig, Config, ConfigError, config_to_toml, load_config, load_config_text
from .config.calibrate import ReferenceRun
from .driver import levels_of
from .errors import UnphysicalError
from .geometry.base import AbstractGeometry
from .gradients import DensityL1, PrimitiveInitial, RunLoss, segment_checkpoints
from .physics import Params
from .precision_check import warn_if_unresolved
from .runner import Problem, build
from .scenes import Noh
from .scenes.noh import radius_and_direction

LOWER = {"c_q": 0.0, "c_l": 0.0, "g1": 0.0, "g2": 0.0, "c_4": 0.0, "gamma": 1.0}
"""Each coefficient is LOWER + softplus(z)."""


def to_unconstrained(name: str, value: float, floor: float) -> float:
    """z with LOWER + softplus(z) = max(value, LOWER + floor)."""
    v = max(value - LOWER[name], floor)
    return float(v + np.log(-np.expm1(-v)))  # log(expm1(v)), stable for large v


def to_physical(name: str, z):
    return LOWER[name] + jax.nn.softplus(z)


def with_values(params: Params, values: dict) -> Params:
    """Params with the named fields replaced."""
    names = list(values)
    return eqx.tree_at(lambda p: [getattr(p, n) for n in names], params, [values[n] for n in names])


def _whole(x: float, what: str) -> int:
    k = round(x)
    if k < 0 or not math.isclose(x, k, rel_tol=1e-9, abs_tol=1e-9):
        raise ConfigError(f"calibrate.reference: {what} is {x:.6g}, not a whole number")
    return int(k)


def conservative_average(rho: np.ndarray, fine: AbstractGeometry, coarse: AbstractGeometry, *, domain: bool = True):
    """Density of the `fine` grid averaged onto the cells of `coarse`: per coarse cell, sum V rho / sum V over the
    fine cells inside it (V the physical volumes). The grids must nest: same geometry, an integer ratio of
    spacings on every axis, and (`domain`) the same domain, else only coarse cell faces on fine ones. Raises a
    one-line ConfigError naming what does not match."""
    if type(fine) is not type(coarse) or fine.name != coarse.name or getattr(fine, "k", 0) != getattr(coarse, "k", 0):
        name = coarse.name + (f" k = {coarse.k}" if hasattr(coarse, "k") else "")
        ref = fine.name + (f" k = {fine.k}" if hasattr(fine, "k") else "")
        raise ConfigError(f"calibrate.reference: geometry {ref} differs from the run's {name}")
    mass = np.asarray(fine.volumes(0)) * np.asarray(rho)
    vol = np.broadcast_to(np.asarray(fine.volumes(0)), mass.shape)
    for axis, ((lo, hi, n), (flo, fhi, fn)) in enumerate(zip(coarse.logical_axes, fine.logical_axes, strict=True)):
        if domain and not (math.isclose(lo, flo, abs_tol=1e-12) and math.isclose(hi, fhi, abs_tol=1e-12)):
            raise ConfigError(
                f"calibrate.reference: domain [{flo:.6g}, {fhi:.6g}] on axis {axis} differs from the run's "
                f"[{lo:.6g}, {hi:.6g}]"
            )
        h = (fhi - flo) / fn
        ratio = _whole((hi - lo) / n / h, f"the ratio of cell sizes on axis {axis} ({fn} reference cells)")
        start = _whole((lo - flo) / h, f"the offset of the run's grid on axis {axis}, in reference cells,")
        if ratio < 1 or start + n * ratio > fn:
            raise ConfigError(f"calibrate.reference: the run's grid on axis {axis} is not inside the reference's")
        mass, vol = (_pool(a, axis, start, n, ratio) for a in (mass, vol))
    return mass / vol


def _pool(a: np.ndarray, axis: int, start: int, n: int, ratio: int) -> np.ndarray:
    """Sums of `ratio` consecutive entries along `axis`, n of them from `start`."""
    a = np.take(a, np.arange(start, start + n * ratio), axis=axis)
    return a.reshape(a.shape[:axis] + (n, ratio) + a.shape[axis + 1 :]).sum(axis=axis + 1)


def reference_config(run_cfg: Config, ref: ReferenceRun, where: str = "calibrate.") -> Config:
    """The config of a run's reference: `ref.config` (default: the run's own resolved config) with `ref.set`."""
    try:
        if ref.config is None:
            other = load_config_text(config_to_toml(run_cfg), ref.set, source=f"{run_cfg.source} (reference)")
        else:
            other = load_config(ref.config, ref.set)
    except ConfigError as err:
        raise ConfigError(f"{where}reference: {err}") from None
    if other.refinement is not None:
        raise ConfigError(f"{where}reference: must be a single-level run (it has a [refinement] table)")
    if other.precision.x64 != run_cfg.precision.x64:
        raise ConfigError(f"{where}reference: precision.x64 must match the run's ({run_cfg.precision.x64})")
    if other.scene.name != run_cfg.scene.name:
        raise ConfigError(f"{where}reference: scene '{other.scene.name}' differs from the run's '{run_cfg.scene.name}'")
    if not math.isclose(other.time.t_end, run_cfg.time.t_end, rel_tol=1e-12):
        raise ConfigError(
            f"{where}reference: time.t_end = {other.time.t_end:.6g} differs from the run's {run_cfg.time.t_end:.6g}"
        )
    return other


def reference_target(problem: Problem, ref_cfg: Config, where: str = "calibrate.") -> list[np.ndarray]:
    """The reference run's final density averaged onto each level of `problem` (`conservative_average`): the
    coarse level must cover the reference's domain, finer levels must nest in it. The reference is run once by the
    production loop; a reference that fails is a one-line ConfigError."""
    from .runner import run

    ref_geometry = build(ref_cfg).geometry
    try:  # the grids are checked before the run
        for k, level in enumerate(problem.levels):
            conservative_average(np.zeros(ref_geometry.shape), ref_geometry, level.geometry, domain=k == 0)
    except ConfigError as err:
        raise ConfigError(where + str(err).removeprefix("calibrate.")) from None
    result = run(ref_cfg)
    if result.failure is not None:
        raise ConfigError(f"{where}reference: the reference run failed: {result.failure}")
    rho = np.asarray(result.states[0].rho)
    return [
        conservative_average(rho, ref_geometry, level.geometry, domain=k == 0) for k, level in enumerate(problem.levels)
    ]


def density_metric(problem: Problem, kind: str = "l1_rho", target: list[np.ndarray] | None = None) -> DensityL1:
    """The differentiable twin of the reported metric, over the composite solution (every level's owned cells):
    `metrics.l1` of density (kind "l1_rho") or Noh's relative L1 over r < 0.8 ("rel_l1_rho"), against the exact
    solution at t_end; kind "reference": the L1 of density against `target` (per level, from `reference_target`)."""
    t, gamma = problem.time.t_end, problem.cfg.physics.gamma
    ref = problem.cfg.refinement
    if ref is not None and ref.window is not None:
        raise ConfigError("refinement.window: calibration needs a static fine level (refinement.extent) for now")
    if kind == "reference":
        if target is None:
            raise ConfigError("calibrate.reference: loss = 'reference' needs the reference run's density")
        exact = [(np.asarray(x),) for x in target]
    else:
        exact = [problem.scene.exact(level.geometry, t, gamma) for level in problem.levels]
    if exact[0] is None:
        raise ConfigError(f"scene.name: '{problem.cfg.scene.name}' has no exact solution to calibrate against")
    if kind == "rel_l1_rho" and not isinstance(problem.scene, Noh):
        raise ConfigError("calibrate.loss: 'rel_l1_rho' is Noh's metric, the scene is " + problem.cfg.scene.name)
    if kind not in ("l1_rho", "rel_l1_rho", "reference"):
        raise ConfigError(f"calibrate.loss: unknown loss {kind!r}")
    weights, norm = [], 0.0
    for level, own, ex in zip(problem.levels, problem.owned, exact, strict=True):
        vol = np.broadcast_to(np.asarray(level.geometry.volumes(0)), own.shape)
        keep = own.copy()
        if kind == "rel_l1_rho":
            keep &= np.asarray(radius_and_direction(level.geometry.centres(0))[0]) < 0.8
        norm += float(vol[keep].sum())
        w = np.where(keep, vol, 0.0)
        weights.append(w / ex[0] if kind == "rel_l1_rho" else w)
    dtype = problem.params.gamma.dtype
    return DensityL1(
        tuple(jnp.asarray(w / norm, dtype) for w in weights),
        tuple(jnp.asarray(ex[0], dtype) for ex in exact),
    )


def problem_loss(
    problem: Problem,
    kind: str = "l1_rho",
    segment: int | None = None,
    target: list[np.ndarray] | None = None,
    derivatives: str = "reverse",
) -> RunLoss:
    """loss(params) -> (scalar, carry) for a built problem (fixed dt or CFL). `segment`: keep as many states as
    checkpointed segments of that many steps would (`gradients.segment_checkpoints`). A CFL run's step count is
    not known before it runs: it is taken as twice the steps of the first step's dt (flows speed up; the
    checkpoints only set how much reverse mode recomputes, never the result). `target` is the reference density of
    kind "reference" (`reference_target`). With `derivatives = "forward"` the loss runs the production loop
    (`jax.jvp` goes through it, and no state is stored)."""
    initial = PrimitiveInitial.of(problem.initial, problem.params)
    metric = density_metric(problem, kind, target)
    if derivatives == "forward":
        return RunLoss(problem.solver, initial, metric, problem.time, kind="lax")
    tc = problem.time
    if tc.dt is not None:
        n_steps = tc.fixed_steps()
    else:
        first_dt = tc.cfl * float(problem.solver.stable_dt(problem.params, problem.initial))
        n_steps = min(tc.max_steps, 2 * math.ceil(tc.t_end / first_dt))
    checkpoints = segment_checkpoints(n_steps, segment) or (n_steps if tc.dt is None else None)
    return RunLoss(problem.solver, initial, metric, problem.time, checkpoints)


class Term(eqx.Module):
    """One run of the objective: its loss, its own parameters (gamma, ...) and its weight."""

    loss: RunLoss
    params: Params
    weight: float = eqx.field(static=True)


class Objective(eqx.Module):
    """sum_i weight_i loss_i(params_i with the calibrated values): values -> (total, (losses, ok flags))."""

    terms: tuple[Term, ...]
    names: tuple[str, ...] = eqx.field(static=True)

    @property
    def derivatives(self) -> str:
        """How `evaluate` differentiates it: "forward" where every run's loop is the plain one (`jax.jvp` goes
        through it, reverse mode does not), else "reverse"."""
        return "forward" if all(term.loss.kind == "lax" for term in self.terms) else "reverse"

    def __call__(self, values: dict):
        total = jnp.zeros((), self.terms[0].params.gamma.dtype)
        losses, ok = [], []
        for term in self.terms:
            loss, carry = term.loss(with_values(term.params, values))
            total = total + term.weight * loss
            losses.append(loss)
            ok.append(carry.status.ok)
        return total, (jnp.stack(losses), jnp.stack(ok))


def build_objective(cfg: Config) -> tuple[Objective, dict[str, float], list[Problem]]:
    """The objective of a calibration config, its start values, and the problems of its runs."""
    cal: CalibrateConfig = cfg.calibrate
    if cal is None:
        raise ConfigError("calibrate: missing (a calibration config is a run config with a [calibrate] table)")
    runs = [(cfg, cal.weight, cal.loss, cal.reference, "calibrate.")]  # ..., where its reference is
    for i, also in enumerate(cal.also):
        where = f"calibrate.also[{i}]: "
        try:
            other = load_config(also.config, also.set)
        except ConfigError as err:
            raise ConfigError(f"{where}{err}") from None
        if other.precision.x64 != cfg.precision.x64:
            raise ConfigError(f"{where}precision.x64: must match the calibration config's ({cfg.precision.x64})")
        runs.append((other, also.weight, also.loss or cal.loss, also.reference, f"calibrate.also[{i}]."))
    start = {n: float(cfg.physics.gamma if n == "gamma" else getattr(cfg.viscosity, n)) for n in cal.params}
    segment = cal.segment or None
    problems, terms = [], []
    for run_cfg, weight, loss, reference, where in runs:
        problem = build(run_cfg)
        warn_if_unresolved(levels_of(problem.initial))  # float32 and cold gas: the gradients would be noise
        target = None
        if loss == "reference":
            target = reference_target(problem, reference_config(run_cfg, reference, where), where)
        problems.append(problem)
        terms.append(Term(problem_loss(problem, loss, segment, target, cal.derivatives), problem.params, weight))
    return Objective(tuple(terms), cal.params), start, problems


@dataclasses.dataclass
class History:
    """Per iteration: the loss, the losses of the runs, the coefficients, the gradient (w.r.t. the coefficients)
    and its norm, and whether the iteration's runs stayed physical (a rejected iteration has ok = False)."""

    names: tuple[str, ...]
    loss: list[float] = dataclasses.field(default_factory=list)
    run_losses: list[list[float]] = dataclasses.field(default_factory=list)
    values: list[dict[str, float]] = dataclasses.field(default_factory=list)
    grads: list[dict[str, float]] = dataclasses.field(default_factory=list)
    grad_norm: list[float] = dataclasses.field(default_factory=list)
    ok: list[bool] = dataclasses.field(default_factory=list)

    @property
    def best(self) -> int:
        """Index of the lowest loss among the accepted iterations."""
        good = [i for i, ok in enumerate(self.ok) if ok]
        if not good:
            raise UnphysicalError("calibration: no iteration had a physical run")
        return min(good, key=lambda i: self.loss[i])

    def arrays(self) -> dict[str, np.ndarray]:
        """Datasets of history.h5: loss, grad_norm, ok, run_losses, one per coefficient, grad_<coefficient>."""
        out = {
            "loss": np.asarray(self.loss),
            "grad_norm": np.asarray(self.grad_norm),
            "ok": np.asarray(self.ok),
            "run_losses": np.asarray(self.run_losses),
        }
        for n in self.names:
            out[n] = np.asarray([v[n] for v in self.values])
            out[f"grad_{n}"] = np.asarray([g[n] for g in self.grads])
        return out


def _optimizer(name: str, lr: float) -> optax.GradientTransformation:
    return optax.adam(lr) if name == "adam" else optax.sgd(lr)


def evaluate(objective: Objective, values: dict):
    """(total, (run losses, ok flags), gradient w.r.t. the coefficients), compiled once per objective: by one
    backward pass, or (`objective.derivatives == "forward"`) by a batch of tangents, one per coefficient, carried
    along the primal run (`jax.jacfwd`: the primal is computed once). Forward mode compiles with the run loop's
    options (`xla_options`: shorter compile and steady time on CPU), reverse mode with XLA's defaults (there the
    options lengthen the compile; docs/design-decisions.md, "Forward-mode calibration compiled as the run's
    loop")."""
    if objective.derivatives == "forward":
        return _forward_mode(objective, values)
    return _reverse_mode(objective, values)


@xla_options.filter_jit
def _forward_mode(objective: Objective, values: dict):
    return value_and_jacfwd(objective, values)


@eqx.filter_jit
def _reverse_mode(objective: Objective, values: dict):
    (total, aux), grad = eqx.filter_value_and_grad(lambda v: objective(v), has_aux=True)(values)
    return total, aux, grad


def value_and_jacfwd(fn: Callable, values: dict):
    """(value, aux, gradient) of a scalar fn(values) -> (value, aux) in forward mode: a batch of tangents, one per
    entry of `values`, carried along one primal evaluation (`jax.jacfwd`)."""

    def with_value(v):
        value, aux = fn(v)
        return value, (value, aux)

    grad, (value, aux) = jax.jacfwd(with_value, has_aux=True)(values)
    return value, aux, grad


def calibrate(
    objective: Objective,
    start: dict[str, float],
    *,
    iterations: int,
    learning_rate: float,
    optimizer: str = "adam",
    floor: float = 1e-3,
    on_iteration: Callable[[int, History], None] | None = None,
) -> History:
    """Minimise the objective from `start`; every evaluation is recorded (the last one after the last step)."""
    names = objective.names
    dtype = objective.terms[0].params.gamma.dtype
    z = {n: jnp.asarray(to_unconstrained(n, start[n], floor), dtype) for n in names}
    opt = _optimizer(optimizer, learning_rate)
    state = opt.init(z)
    history = History(names)
    scale = 1.0
    prev = None  # the last accepted point: (z, optimiser state, gradient in z)
    for it in range(iterations + 1):
        values = {n: to_physical(n, z[n]) for n in names}
        total, (losses, ok), g = evaluate(objective, values)
        g_z = {n: g[n] * jax.nn.sigmoid(z[n]) for n in names}  # d softplus / dz = sigmoid
        good = bool(jnp.all(ok)) and math.isfinite(float(total))
        history.loss.append(float(total))
        history.run_losses.append([float(x) for x in losses])
        history.values.append({n: float(values[n]) for n in names})
        history.grads.append({n: float(g[n]) for n in names})
        history.grad_norm.append(float(np.sqrt(sum(float(g[n]) ** 2 for n in names))))
        history.ok.append(good)
        if on_iteration is not None:
            on_iteration(it, history)
        if it == iterations:
            break
        if good:
            prev = (z, state, g_z)
        elif prev is None:
            raise UnphysicalError("calibration: the run at the starting point is not physical")
        else:  # reject: back to the last accepted point, with half the step
            scale *= 0.5
        z, state, g_z = prev
        with jax.numpy_dtype_promotion("standard"):  # optax mixes its int32 step count with floats
            updates, state = opt.update(g_z, state, z)
        z = optax.apply_updates(z, jax.tree.map(lambda u, s=scale: s * u, updates))
    return history


def best_toml(history: History, source: str) -> str:
    """A TOML snippet of the best coefficients: `pgamr run CONFIG --params best.toml` merges it."""
    i = history.best
    v = history.values[i]
    visc = {n: v[n] for n in history.names if n != "gamma"}
    lines = [
        f"# Calibrated by `pgamr calibrate {source}`: iteration {i}, loss {history.loss[i]:.6g} "
        f"(start {history.loss[0]:.6g}).",
        "# Use: pgamr run CONFIG --params best.toml, or paste the tables into a config, or pass",
        "#   " + " ".join(f"--set {'physics' if n == 'gamma' else 'viscosity'}.{n}={v[n]!r}" for n in history.names),
    ]
    if visc:
        lines += ["", "[viscosity]", *(f"{n} = {x!r}" for n, x in visc.items())]
    if "gamma" in v:
        lines += ["", "[physics]", f"gamma = {v['gamma']!r}"]
    return "\n".join(lines) + "\n"


@xla_options.filter_jit
def final_carries(objective: Objective, values: dict) -> list:
    """The final carries of the objective's runs at the given coefficients (forward only, compiled once, as the
    run's loop)."""
    return [term.loss(with_values(term.params, values))[1] for term in objective.terms]


def run_metrics(objective: Objective, problems: list[Problem], values: dict[str, float]) -> list[dict]:
    """Each run's reported metrics (`Result.errors`) at the given coefficients, from the differentiable runs
    themselves (the production while loop gives the same to round-off: same arithmetic, fused differently)."""
    from .driver import RunTimings, failure_message
    from .runner import Result

    dtype = objective.terms[0].params.gamma.dtype
    traced = {n: jnp.asarray(v, dtype) for n, v in values.items()}
    out = []
    for problem, carry in zip(problems, final_carries(objective, traced), strict=True):
        at = dataclasses.replace(problem, params=with_values(problem.params, traced))
        failure = failure_message(carry.status, tuple(lv.geometry.shape for lv in problem.levels))
        result = Result(at, carry, RunTimings(0.0, 0.0), failure)
        out.append({"config": problem.cfg.source, "failure": failure, "errors": {} if failure else result.errors()})
    return out


def run_calibration(cfg: Config, out_dir, *, progress: bool = True) -> str:
    """`pgamr calibrate`: calibrate, then write history.h5, best.toml, history.png and summary.json to out_dir;
    returns a one-line report."""
    import json
    import time
    from pathlib import Path

    from . import io, plots
    from .config import config_to_toml

    objective, start, problems = build_objective(cfg)
    cal: CalibrateConfig = cfg.calibrate
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cal.iterations + 1, unit="it", leave=False, disable=None)

    def on_iteration(i: int, h: History) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"loss {h.loss[-1]:.4g}")

    tic = time.perf_counter()
    history = calibrate(
        objective,
        start,
        iterations=cal.iterations,
        learning_rate=cal.learning_rate,
        optimizer=cal.optimizer,
        floor=cal.floor,
        on_iteration=on_iteration,
    )
    wall = time.perf_counter() - tic
    if bar is not None:
        bar.close()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = history.arrays()
    io.write_history(out / "history.h5", arrays, {"config": config_to_toml(cfg), "names": ",".join(history.names)})
    (out / "best.toml").write_text(best_toml(history, cfg.source))
    plots.plot_history(
        out / "history.png",
        arrays["loss"],
        {n: arrays[n] for n in history.names},
        arrays["ok"],
        title=f"calibration of {Path(cfg.source).stem}",
    )
    b = history.best
    dtype = objective.terms[0].params.gamma.dtype
    start_loss = float(evaluate(objective, {n: jnp.asarray(v, dtype) for n, v in start.items()})[0])
    summary = {
        "config": cfg.source,
        "iterations": cal.iterations,
        "wall_s": wall,
        "start": {"loss": start_loss, "values": start, "runs": run_metrics(objective, problems, start)},
        "first_iterate": {"loss": history.loss[0], "values": history.values[0]},
        "best": {
            "iteration": b,
            "loss": history.loss[b],
            "values": history.values[b],
            "runs": run_metrics(objective, problems, history.values[b]),
        },
        "rejected": int(sum(not ok for ok in history.ok)),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    vals = ", ".join(f"{n} = {history.values[b][n]:.4g}" for n in history.names)
    drop = 1.0 - history.loss[b] / start_loss
    return (
        f"calibrate: loss {start_loss:.4g} -> {history.loss[b]:.4g} ({100 * drop:.1f} % lower, iteration {b}) "
        f"in {wall:.3g} s; {vals}; output in {out}"
    )
