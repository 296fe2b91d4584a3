"""The `pgamr` command line: `pgamr run [CONFIG] [--out DIR] [--set KEY=VALUE ...] [--params FILE]`,
`pgamr calibrate CONFIG [--out DIR] [--set KEY=VALUE ...]`, `pgamr scenes`,
`pgamr bench [--quick] [--out DIR] [--only PROBLEM ...] [--no-peers]`.

Compiled programs are kept in a persistent cache ($PGAMR_COMPILE_CACHE, default ~/.cache/pgamr-jax/xla; "off"
disables it; see `compile_cache`), so a repeated run of the same set-up loads its program instead of compiling.

Exit codes, chosen by the error's class (`errors`), never by where it was raised: 0 success; 2 bad input
(`config.ConfigError`, `io.SnapshotError`, `errors.InputError`: one line naming the key or value, no traceback),
found before anything is compiled, the output directory included; 3 the run went unphysical (the guard's finding:
step, time, cell and quantity; the last good state is written as last_good.h5; `errors.UnphysicalError` for
calibrate); 4 the XLA runtime failed (`errors.RUNTIME_ERRORS`: out of memory, a lost device): not the input's
fault nor the physics', so neither 2 nor 3. Any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNPHYSICAL, EXIT_RUNTIME = 0, 2, 3, 4


def _out_dir_problem(out: Path) -> str | None:
    """Why `out` cannot become the output directory (None if it can), checked before a run so that a bad --out
    costs no compile or run: the nearest existing ancestor must be a writable directory, and `out` itself, if it
    exists, a directory."""
    if out.exists() and not out.is_dir():
        return f"--out {out}: exists and is not a directory"
    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        return f"--out {out}: {probe} is not a directory"
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"--out {out}: {probe} is not writable"
    return None


def _runtime_message(err: BaseException) -> str:
    """One line for an XLA runtime error: its first line, which names the status (RESOURCE_EXHAUSTED, ...)."""
    first = next((line.strip() for line in str(err).splitlines() if line.strip()), type(err).__name__)
    return f"pgamr: XLA runtime error (device memory or device failure, not the input): {first}"


def _format_warning(message, category, filename, lineno, line=None, _default=warnings.formatwarning) -> str:
    """Our own warnings (precision) as one line like the errors; others as Python shows them."""
    from .precision_check import PrecisionWarning

    if issubclass(category, PrecisionWarning):
        return f"pgamr: warning: {message}\n"
    return _default(message, category, filename, lineno, line)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"pgamr: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pgamr", description="Multilevel particle-grid solver for compressible gas dynamics.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a config file or preset (default: the built-in default preset)")
    r.add_argument("config", nargs="?", default=None, help="path to a TOML file, or a preset name")
    r.add_argument("--out", default=None, help="output directory (default: output.dir or runs/<preset>)")
    r.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key by dotted path; VALUE is a TOML value",
    )
    r.add_argument(
        "--restart",
        default=None,
        metavar="SNAPSHOT",
        help="continue the run stored in a snapshot (its own config unless CONFIG is given)",
    )
    r.add_argument(
        "--params",
        default=None,
        metavar="FILE",
        help="a TOML snippet (e.g. calibrate's best.toml) whose keys override the config, before any --set",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--distributed",
        nargs="?",
        const="auto",
        default=None,
        metavar="COORDINATOR:PORT,PROCESSES,RANK",
        help="one process of a multi-host run: call jax.distributed.initialize() first (no value: detected, as "
        "under Slurm or Open MPI); process 0 writes the outputs",
    )
    c = sub.add_parser("calibrate", help="calibrate viscosity / heat-flux coefficients by gradient descent")
    c.add_argument("config", help="a config with a [calibrate] table (path or preset name)")
    c.add_argument("--out", default=None, help="output directory (default: output.dir or runs/<preset>)")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="as for run")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    sub.add_parser("scenes", help="list scenes, their parameters, and the presets")
    from .bench.cases import PROBLEMS

    b = sub.add_parser("bench", help="speed against accuracy: the benchmark matrix, peers, charts")
    b.add_argument("--quick", action="store_true", help="the small matrix (under 5 minutes on 2 CPU cores)")
    b.add_argument("--out", default="benchmarks/results", help="directory for the JSON results and the charts")
    b.add_argument("--only", nargs="+", choices=PROBLEMS, default=[], metavar="PROBLEM", help="some problems only")
    b.add_argument("--no-peers", action="store_true", help="our runs only (no pyro2, jf1uids or astronomix)")
    return p


def _cmd_scenes() -> int:
    from .config import SCENES, list_presets

    for name, schema in SCENES.items():
        print(f"{name} ({', '.join(schema.geometries)}): {schema.description}")
        for pname, spec in schema.params.items():
            default = "required" if spec.required else f"default {spec.default!r}"
            print(f"    {pname} ({default}): {spec.doc}")
    print("presets: " + ", ".join(list_presets()))
    return EXIT_OK


def _distributed(spec: str) -> None:
    """jax.distributed.initialize() from 'auto' or 'COORDINATOR:PORT,PROCESSES,RANK'."""
    import jax

    if spec == "auto":
        jax.distributed.initialize()
        return
    parts = spec.split(",")
    if len(parts) != 3 or ":" not in parts[0] or not (parts[1].isdigit() and parts[2].isdigit()):
        raise ValueError(f"--distributed '{spec}': expected COORDINATOR:PORT,PROCESSES,RANK")
    jax.distributed.initialize(parts[0], int(parts[1]), int(parts[2]))


def _cmd_run(args) -> int:
    from . import io
    from .config import ConfigError, load_config, load_config_text, overrides_from_file

    if args.distributed is not None:
        try:
            _distributed(args.distributed)
        except ValueError as err:
            print(f"pgamr: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT

    try:
        overrides = list(args.overrides)
        if args.params is not None:
            overrides = overrides_from_file(args.params) + overrides
        if args.restart is not None and args.config is None:
            snap = io.read_snapshot(args.restart)
            cfg = load_config_text(snap.config, overrides, source=str(args.restart))
        else:
            cfg = load_config(args.config, overrides)
    except (ConfigError, io.SnapshotError) as err:
        print(f"pgamr: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out or cfg.output.dir or Path("runs") / Path(cfg.source).stem)
    problem = _out_dir_problem(out)
    if problem is not None:
        print(f"pgamr: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    import jax

    from . import compile_cache
    from . import runner as runmod
    from .errors import RUNTIME_ERRORS, InputError

    compile_cache.enable()
    runmod.set_precision(cfg)
    try:
        snapshots = out / "snapshots" if cfg.output.every is not None else None
        result = runmod.run(cfg, progress=not args.quiet, restart=args.restart, snapshot_dir=snapshots)
    except RUNTIME_ERRORS as err:
        print(_runtime_message(err), file=sys.stderr)
        return EXIT_RUNTIME
    except (ConfigError, io.SnapshotError, InputError) as err:  # found once the run is built (restart, dt check)
        print(f"pgamr: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if jax.process_index() == 0:  # a multi-host run: the state is gathered, one process writes
        runmod.write_outputs(result, out)
    if result.failure is not None:
        print(f"pgamr: {result.failure}; last good state in {out / 'last_good.h5'}", file=sys.stderr)
        return EXIT_UNPHYSICAL
    errs = result.errors()
    err_txt = ", ".join(f"{k} = {v:.4g}" for k, v in errs.items())
    print(
        f"{cfg.scene.name}: t = {result.time:.6g} in {result.steps} steps, {result.timings.wall_s:.3g} s "
        f"(+ {result.timings.compile_s:.3g} s compile){'; ' + err_txt if err_txt else ''}; output in {out}"
    )
    return EXIT_OK


def _cmd_calibrate(args) -> int:
    from . import io
    from .config import ConfigError, load_config
    from .errors import RUNTIME_ERRORS, InputError, UnphysicalError

    try:
        cfg = load_config(args.config, args.overrides)
        from . import compile_cache
        from . import runner as runmod

        compile_cache.enable()
        runmod.set_precision(cfg)
        from .calibrate import run_calibration

        out = Path(args.out or cfg.output.dir or Path("runs") / Path(cfg.source).stem)
        problem = _out_dir_problem(out)
        if problem is not None:
            raise ConfigError(problem)
        report = run_calibration(cfg, out, progress=not args.quiet)
    except (ConfigError, io.SnapshotError, InputError) as err:
        print(f"pgamr: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RUNTIME_ERRORS as err:
        print(_runtime_message(err), file=sys.stderr)
        return EXIT_RUNTIME
    except UnphysicalError as err:  # the run at the starting point (or at every iteration) is unphysical
        print(f"pgamr: {err}", file=sys.stderr)
        return EXIT_UNPHYSICAL
    print(report)
    return EXIT_OK


def _cmd_bench(args) -> int:
    out = Path(args.out)
    problem = _out_dir_problem(out)
    if problem is not None:
        print(f"pgamr: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from .bench.suite import run_suite

    run_suite(quick=args.quick, only=tuple(args.only), peers=not args.no_peers, out_dir=out)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    warnings.formatwarning = _format_warning
    if args.command == "scenes":
        return _cmd_scenes()
    if args.command == "calibrate":
        return _cmd_calibrate(args)
    if args.command == "bench":
        return _cmd_bench(args)
    return _cmd_run(args)


if __name__ == "__main__":
    sys.exit(main())
