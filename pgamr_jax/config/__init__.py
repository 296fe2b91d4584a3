"""Run configuration: TOML presets and files, ``--set`` overrides, validation, and a TOML writer.

Why: every run is described by plain TOML so that it can be stored next to its results and replayed. All checking
happens here, at the edge, before any array is allocated: a bad value is reported as one :class:`ConfigError` line
naming the offending key by its dotted path (``scene.left.rho: must be > 0, got -1.0``). Turning a
:class:`Config` into geometries, states and solvers is done elsewhere (`pgamr_jax.runner`).

The package, by concern (each module imports only those above it)::

    checks     value checkers and ConfigError
    schema     what a scene file declares (SceneSchema, ParamSpec)
    tables     the table dataclasses; names from their owners (scenes, remeshing, physics)
    calibrate  the [calibrate] table of `pgamr calibrate`
    writing    TOML text (tomli_w)
    loading    Config, files, presets, --set overrides
    reference  the configuration reference (docs/configuration.md), generated from the above

Layout of a config file (tables and keys; every key and default in docs/configuration.md)::

    [scene]      name = "riemann", plus the scene's parameters (see ``SCENES``)
    [physics]    gamma
    [grid]       geometry, n, lo, hi, r_max, n_theta, k
    [time]       t_end, and exactly one of cfl / dt
    [numerics]   rk, kernel, limiter
    [viscosity]  c_q, c_l, g1, g2, c_4
    [output]     dir, every
    [precision]  x64
    [refinement] ratio, extent   (optional; absent = one level)
    [calibrate]  what `pgamr calibrate` minimises (optional; ignored by `pgamr run`)
    [parallel]   devices         (optional; absent = one device)
"""

from ..physics import HYPERVISCOSITY
from ..scenes.registry import SCENES
from .calibrate import FREE_PARAMS, LOSSES, OPTIMIZERS, AlsoRun, CalibrateConfig
from .checks import ConfigError
from .loading import (
    DEFAULT_PRESET,
    Config,
    config_from_dict,
    list_presets,
    load_config,
    load_config_text,
    overrides_from_file,
)
from .schema import REQUIRED, ParamSpec, SceneSchema
from .tables import (
    GEOMETRIES,
    KERNELS,
    LIMITERS,
    MAPPED_GEOMETRIES,
    RADIAL_K,
    RK_METHODS,
    GridConfig,
    NumericsConfig,
    OutputConfig,
    ParallelConfig,
    PhysicsConfig,
    PrecisionConfig,
    RefinementConfig,
    SceneConfig,
    TimeConfig,
    ViscosityConfig,
)
from .writing import TABLES, config_to_toml, dumps_toml

__all__ = [
    "DEFAULT_PRESET",
    "FREE_PARAMS",
    "GEOMETRIES",
    "HYPERVISCOSITY",
    "KERNELS",
    "LIMITERS",
    "LOSSES",
    "MAPPED_GEOMETRIES",
    "OPTIMIZERS",
    "RADIAL_K",
    "REQUIRED",
    "RK_METHODS",
    "SCENES",
    "TABLES",
    "AlsoRun",
    "CalibrateConfig",
    "Config",
    "ConfigError",
    "GridConfig",
    "NumericsConfig",
    "OutputConfig",
    "ParallelConfig",
    "ParamSpec",
    "PhysicsConfig",
    "PrecisionConfig",
    "RefinementConfig",
    "SceneConfig",
    "SceneSchema",
    "TimeConfig",
    "ViscosityConfig",
    "config_from_dict",
    "config_to_toml",
    "dumps_toml",
    "list_presets",
    "load_config",
    "load_config_text",
    "overrides_from_file",
]
