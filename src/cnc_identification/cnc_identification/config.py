"""The identification node's parameter table and the settings it builds, free of ROS.

Every parameter is declared once here (:data:`SPECS`); :func:`settings_from_values` turns a
full set of values into the experiment settings (:class:`.plan.ExperimentSettings`, which
validates them with the core) and the estimation settings passed to
:func:`.identify.identify_axis`. The ``cnc identify`` command uses the same two to reject a
bad request before it starts the graph.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from cnc_common.errors import ConfigError
from cnc_common.interface import ParamSpec
from cnc_common.table_a2 import TABLE_A2_TS

from .cloe import Method
from .experiment import SafetyLimits
from .plan import ExperimentSettings

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = ["SPECS", "EstimationSettings", "defaults", "settings_from_values"]

SPECS = [
    ParamSpec("axes", ["x", "y"], "Names of all machine axes (the reference columns).",
              read_only=True),
    ParamSpec("identify", ["x", "y"], "Axes to identify, one after the other in this order.",
              read_only=True),
    ParamSpec("ts", TABLE_A2_TS, "Sample time of the position loop.", "s", 1e-5, 1.0,
              read_only=True),
    ParamSpec("kp", 1.0, "P gain the axis nodes run during the experiment (R = S = T = Kp; "
              "the thesis uses 1 V/mm).", "V/mm", 1e-6, 100.0, read_only=True),
    ParamSpec("prbs.bits", 9, "PRBS shift-register length n (period 2^n - 1 bits).", "bits",
              2, 32, read_only=True),
    ParamSpec("prbs.divider", 2, "PRBS clock divider p: every bit is held p samples.", "", 1,
              1000, read_only=True),
    ParamSpec("prbs.amplitude", 0.1, "PRBS amplitude a around the start position.", "mm",
              1e-6, 10.0, read_only=True),
    ParamSpec("prbs.length", 4000, "PRBS samples recorded per axis.", "samples", 10, 10**7,
              read_only=True),
    ParamSpec("settle_samples", 200, "Standstill before each axis's PRBS.", "samples", 1,
              10**6, read_only=True),
    ParamSpec("return_samples", 300, "Samples after each PRBS for the axis to return to its "
              "start.", "samples", 1, 10**6, read_only=True),
    ParamSpec("tail_samples", 500, "Final hold after the last experiment.", "samples", 0,
              10**6, read_only=True),
    ParamSpec("limits.max_following_error", 0.5, "Abort when |r - y| of an axis exceeds this.",
              "mm", 1e-6, 1e3, read_only=True),
    ParamSpec("limits.max_command", 10.0, "Abort when |u| of an axis exceeds this.", "V", 1e-6,
              1e3, read_only=True),
    ParamSpec("limits.max_excursion", 2.0, "Abort when an axis moves this far from its start.",
              "mm", 1e-6, 1e4, read_only=True),
    ParamSpec("limits.standstill", 0.005, "Abort when an axis moves this far from its start "
              "during the standstill before its PRBS.", "mm", 1e-9, 1e3, read_only=True),
    ParamSpec("estimate.na", 2, "Order nA of A1 (A = A1 (1 - q^-1)).", "", 1, 10,
              read_only=True),
    ParamSpec("estimate.nb", 2, "Order nB of B.", "", 0, 10, read_only=True),
    ParamSpec("estimate.delay_min", 1, "Smallest delay d searched.", "samples", 1, 100,
              read_only=True),
    ParamSpec("estimate.delay_max", 4, "Largest delay d searched.", "samples", 1, 100,
              read_only=True),
    ParamSpec("estimate.methods", ["cloe", "fcloe", "afcloe", "xcloe"],
              "Methods compared (Table A.1).", read_only=True),
    ParamSpec("estimate.passes", 12, "Maximum passes over the data per method.", "", 1, 1000,
              read_only=True),
    ParamSpec("estimate.refine", False, "Finish each model with the output-error "
              "(maximum-likelihood) refinement, which reaches the Cramer-Rao bound; false "
              "keeps the CLOE-family model of the thesis's procedure.", read_only=True),
    ParamSpec("push_check", True, "Refuse to push a model whose 3-sigma band contains a "
              "model that makes the P loop of a model-based law (matched loop gain 100/s) "
              "unstable.", read_only=True),
    ParamSpec("push", False, "Push each model into the running axis node (model.b, model.a, "
              "model.delay in one atomic call) before the run ends.", read_only=True),
    ParamSpec("push_node", "axis_{axis}", "Name of the node a model is pushed into "
              "({axis} is replaced by the axis name).", read_only=True),
    ParamSpec("push_timeout", 10.0, "Time to wait for an axis node's parameter service.", "s",
              0.1, 600.0, read_only=True),
    ParamSpec("output_dir", "", "Folder for identification.json, identified_params.yaml and "
              "records.npz; empty writes nothing.", read_only=True),
    ParamSpec("chunk", 25, "Reference samples per message.", "samples", 1, 100000),
    ParamSpec("lookahead", 50, "Samples sent ahead of the plant during the experiments "
              "(must exceed the axis nodes' preview; bounds the abort latency).", "samples",
              1, 100000, read_only=True),
    ParamSpec("hold_lookahead", 500, "Samples sent ahead while the models are computed.",
              "samples", 1, 100000, read_only=True),
    ParamSpec("peer_timeout", 10.0, "Fault when joint_states stop for this long mid-run.",
              "s", 0.1, 3600.0),
    ParamSpec("exit_at_end", True, "Exit once the run ended; false keeps serving the latched "
              "models."),
]


def defaults() -> dict[str, Any]:
    """Return the default value of every parameter, by name."""
    return {spec.name: spec.default for spec in SPECS}


@dataclass(frozen=True)
class EstimationSettings:
    """What :func:`identify_axis` is called with (see the ``estimate.*`` parameters)."""

    orders: tuple[int, int]
    delays: tuple[int, ...]
    methods: tuple[str, ...]
    passes: int
    refine: bool = False


def settings_from_values(values: Mapping[str, Any]) -> tuple[ExperimentSettings,
                                                            EstimationSettings]:
    """Return the experiment and estimation settings of the parameter values.

    Raises:
        IdentificationError: an inadmissible setting (the core names value and limit).
        ConfigError: an unknown method or an empty delay range.
    """
    limits = SafetyLimits(max_following_error=float(values["limits.max_following_error"]),
                          max_command=float(values["limits.max_command"]),
                          max_excursion=float(values["limits.max_excursion"]))
    experiment = ExperimentSettings(
        ts=float(values["ts"]), kp=float(values["kp"]), bits=int(values["prbs.bits"]),
        divider=int(values["prbs.divider"]), amplitude=float(values["prbs.amplitude"]),
        length=int(values["prbs.length"]), settle=int(values["settle_samples"]),
        return_samples=int(values["return_samples"]), tail=int(values["tail_samples"]),
        limits=limits, standstill_tolerance=float(values["limits.standstill"]))
    names = [str(m) for m in values["estimate.methods"]]
    valid = ", ".join(str(m) for m in Method)
    bad = [m for m in names if m not in {str(v) for v in Method}]
    if bad or not names:
        raise ConfigError(f"estimate.methods={names} must be one or more of {valid}")
    low, high = int(values["estimate.delay_min"]), int(values["estimate.delay_max"])
    if high < low:
        raise ConfigError(f"estimate.delay_max={high} is below estimate.delay_min={low}")
    estimation = EstimationSettings((int(values["estimate.na"]), int(values["estimate.nb"])),
                                    tuple(range(low, high + 1)), tuple(names),
                                    int(values["estimate.passes"]),
                                    bool(values.get("estimate.refine", False)))
    return experiment, estimation
