r"""Is an identified model safe to push? Its uncertainty band against the laws' stability.

A model-based law (ZPETC, TSEEC, ...) runs the P position loop with the gain the axis is
tuned to, by default the matched loop gain K = Kp Kv = 100/s of the nominal model, and relies
on a stable :math:`A_1` and a positive velocity gain. The model is refused when some model
inside its ``n_sigma`` band breaks one of these: the models checked are θ ± 3σ along every
principal axis of the covariance (the extremes of the 3σ ellipsoid). Each is checked with the
contract's own rules (:class:`cnc_common.transfer_function.TransferFunction` and its causality
and static-gain validators) and, for the loop, by the closed-loop poles of
:math:`A + K_p q^{-d} B` under the nominal model's matched :math:`K_p`: the same criterion
as the axis nodes' stable gain range (the gain margin, checked there against these poles), so
a pushed model that passes here is one the axis nodes accept.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from cnc_common.errors import TransferFunctionError
from cnc_common.transfer_function import (
    TransferFunction,
    causality_problem,
    static_gain_problem,
)

from .uncertainty import N_SIGMA, ModelUncertainty

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = ["DEFAULT_LOOP_GAIN", "band_problem", "push_problem"]

#: Loop gain K = Kp Kv [1/s] the model-based laws are tuned to (matched_gains' default).
DEFAULT_LOOP_GAIN = 100.0


def band_problem(uncertainty: ModelUncertainty, *, loop_gain: float = DEFAULT_LOOP_GAIN,
                 n_sigma: float = N_SIGMA, axis: str = "") -> str | None:
    """Why a model of the band makes the P loop of a model-based law unstable, or None."""
    n_a, delay, ts = uncertainty.n_a, uncertainty.delay, uncertainty.ts
    theta = np.asarray(uncertainty.theta)
    nominal = _axis_model(theta, n_a=n_a, delay=delay, ts=ts)
    if isinstance(nominal, str):
        return f"the nominal model: {nominal}"
    kp = loop_gain / nominal.velocity_gain
    for label, point in uncertainty.extremes(n_sigma=n_sigma):
        radius = float(np.max(np.abs(np.roots(np.concatenate([[1.0], point[:n_a]])))))
        if radius >= 1.0:
            return (f"the model at {label} has an unstable A1 (largest root magnitude "
                    f"{radius:.4f} >= 1)")
        model = _axis_model(point, n_a=n_a, delay=delay, ts=ts)
        if isinstance(model, str):
            return f"the model at {label}: {model}"
        if model.velocity_gain <= 0.0:
            return (f"the model at {label} has a velocity gain {model.velocity_gain:.4g} "
                    "mm/s/V <= 0")
        radius = float(np.max(np.abs(model.closed_loop_poles(r=(kp,)))))
        if radius >= 1.0:
            name = f"axis {axis} " if axis else ""
            return (f"the model at {label}: {name}P loop with kp={kp:.6g} V/mm (the matched "
                    f"loop gain K = {loop_gain:g}/s of the nominal model) has a closed-loop "
                    f"pole of magnitude {radius:.4f} >= 1")
    return None


def push_problem(axis: str, summary: Mapping[str, Any], *,
                 loop_gain: float = DEFAULT_LOOP_GAIN) -> str | None:
    """:func:`band_problem` of an identification summary (None when it has no covariance)."""
    data = summary.get("uncertainty")
    if not data:
        return None
    return band_problem(ModelUncertainty.from_dict(data), loop_gain=loop_gain, axis=axis)


def _axis_model(theta: np.ndarray, *, n_a: int, delay: int,
                ts: float) -> TransferFunction | str:
    """The transfer function of θ (A = A1 (1 - q^-1)), or the reason it is unusable."""
    a = np.convolve(np.concatenate([[1.0], theta[:n_a]]), [1.0, -1.0])
    try:
        model = TransferFunction(tuple(theta[n_a:].tolist()), tuple(a.tolist()), delay, ts)
    except TransferFunctionError as error:
        return str(error)
    return causality_problem(model) or static_gain_problem(model) or model
