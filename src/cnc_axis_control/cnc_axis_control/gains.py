"""Matched loop gains and the stable gain range of the P position loop (thesis ch. 3-4).

With u = Kp (r - y) and an axis model with velocity gain Kv, the loop gain is K = Kp Kv (1/s).
For a ramp r = v t the steady-state following error is exactly e_ss = v / K (the discrete loop is
type 1 and its velocity constant is Kp B(1)/(A1(1) Ts)). Matched dynamics means equal K on every
axis; then a straight line has zero steady-state contour error, while unequal gains leave

    eps_ss = v sin(theta) cos(theta) (1/K_y - 1/K_x)

on a line at angle theta. The largest stable Kp is the gain margin of q^-d B/A: 1/|G| at the
phase-crossover frequencies (arg G = -180 deg), checked against the closed-loop poles.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq

from cnc_axis_control.errors import ControllerError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from cnc_axis_control.model import AxisModel

__all__ = ["check_kp", "kp_stability_limit", "matched_gains"]

_GRID = 4096


def kp_stability_limit(model: AxisModel) -> float:
    """Return the largest Kp (V/mm) that keeps the P loop stable (the gain margin).

    The phase crossovers are found on a fine frequency grid up to Nyquist and refined with
    Brent's method; returns ``inf`` when the phase never crosses -180 deg.
    """
    f = np.linspace(1e-6, 0.5 / model.ts, _GRID)

    def imag(freq: float) -> float:
        return float(model.frequency_response(np.array([freq]))[0].imag)

    g = model.frequency_response(f)
    limit = math.inf
    for i in np.nonzero(np.sign(g.imag[:-1]) != np.sign(g.imag[1:]))[0]:
        root = brentq(imag, f[i], f[i + 1], xtol=1e-12)
        value = model.frequency_response(np.array([root]))[0]
        if value.real < 0.0:
            limit = min(limit, 1.0 / abs(value))
    return limit


def check_kp(model: AxisModel | None, kp: float, *, axis: str = "") -> str | None:
    """Return why ``kp`` (V/mm) is not a stable P gain for ``model``, or None if it is."""
    name = f"axis {axis} " if axis else ""
    if not math.isfinite(kp) or kp <= 0.0:
        return f"{name}kp={kp} V/mm must be positive and finite"
    if model is None:
        return None
    limit = kp_stability_limit(model)
    if kp >= limit:
        return (f"{name}kp={kp:.6g} V/mm is outside the stable range 0 < kp < {limit:.6g} V/mm "
                "computed from the axis model")
    return None


def matched_gains(
    models: Mapping[str, AxisModel], *, loop_gain: float = 100.0
) -> dict[str, float]:
    """Return Kp per axis (V/mm) so that every axis has Kp Kv = ``loop_gain`` (1/s).

    Raises:
        ControllerError: the loop gain is not positive or a resulting Kp is unstable.
    """
    if not math.isfinite(loop_gain) or loop_gain <= 0.0:
        raise ControllerError(f"loop gain K={loop_gain} 1/s must be positive")
    gains = {axis: loop_gain / model.velocity_gain for axis, model in models.items()}
    for axis, kp in gains.items():
        reason = check_kp(models[axis], kp, axis=axis)
        if reason is not None:
            raise ControllerError(f"matched loop gain K={loop_gain} 1/s: {reason}")
    return gains
