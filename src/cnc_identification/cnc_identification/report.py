r"""Plain-data results of an identification and their presentation (no ROS).

* :func:`summarize` turns an :class:`~.identify.IdentificationResult` into JSON-friendly data:
  the selected model (:meth:`DiscreteModel.to_dict`), every (method, delay) candidate with
  its validation figures, and the delay search;
* :func:`model_message` is the JSON text of the latched ``/cnc/<axis>/model`` topic;
* :func:`axis_params` is the ROS params document the axis nodes load with ``--params-file``;
* :func:`format_tables` prints the results in the layout of Tables A.1 (per method R(0) and
  :math:`\max|R_N|`) and A.2 (the selected model's coefficients) of the thesis.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any

from cnc_common.transfer_function import TransferFunction

from .uncertainty import ModelUncertainty

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from .identify import IdentificationResult

__all__ = ["axis_params", "format_tables", "model_message", "polynomial_text", "summarize"]

#: Method names as the thesis prints them.
METHOD_LABELS = {"cloe": "CLOE", "fcloe": "F-CLOE", "afcloe": "AF-CLOE", "xcloe": "X-CLOE",
                 "ls": "LS"}


def _number(value: float) -> float | None:
    """A float for JSON (NaN and infinities become None)."""
    return float(value) if math.isfinite(value) else None


def summarize(result: IdentificationResult, *, uncertainty: bool = False) -> dict[str, Any]:
    """Return the plain-data summary of one axis's identification.

    With ``uncertainty`` the summary has an ``uncertainty`` entry too
    (:meth:`.uncertainty.ModelUncertainty.to_dict`, None when it could not be computed).
    """
    model = result.model
    candidates = []
    for cand in sorted(result.candidates, key=lambda c: (c.delay, c.method)):
        entry: dict[str, Any] = {"method": cand.method, "delay": cand.delay,
                                 "selected": cand == result.selected}
        if cand.validation is not None and cand.estimate is not None:
            v = cand.validation
            entry |= {"r0": _number(v.r0), "rn_max": _number(v.rn_max),
                      "threshold": _number(v.threshold), "passed": bool(v.passed),
                      "passes": cand.estimate.passes, "failure": None}
        else:
            entry |= {"r0": None, "rn_max": None, "threshold": None, "passed": False,
                      "passes": 0, "failure": cand.failure}
        candidates.append(entry)
    out = {
        "model": model.to_dict(),
        "a1": list(model.a1),
        "candidates": candidates,
        "admissible_delays": list(result.delay_selection.admissible),
        "alpha": result.alpha,
        "n_samples": result.n_samples,
    }
    if uncertainty:
        out["uncertainty"] = (None if result.uncertainty is None
                              else result.uncertainty.to_dict())
    return out


def model_message(axis: str, model: Mapping[str, Any], *, time: str) -> str:
    """Return the JSON of ``/cnc/<axis>/model``: the model dict plus axis and time (ISO 8601).

    The keys are those of :meth:`DiscreteModel.to_dict` (``a``: A, ``b``: B, ``delay``: d,
    ``ts``: Ts, ``method``, ``r0``/``rn_max``/``passed_validation``: validation figures,
    ``n_samples``: data length), so :meth:`DiscreteModel.from_dict` reads it back.
    """
    return json.dumps({"axis": axis, **dict(model), "time": time})


def axis_params(models: Mapping[str, Mapping[str, Any]], *, node: str = "axis_{axis}"
                ) -> dict[str, Any]:
    """Return ``{axis_<name>: {ros__parameters: {model.b, model.a, model.delay}}}``.

    ``models`` are :meth:`DiscreteModel.to_dict` dicts by axis; the parameter names and
    types are those of :meth:`cnc_common.transfer_function.TransferFunction.to_parameters`.
    """
    return {node.format(axis=axis): {"ros__parameters": TransferFunction.from_coefficients(
        model["b"], model["a"], int(model["delay"]), float(model["ts"])).to_parameters(),
    } for axis, model in models.items()}


def polynomial_text(coefficients: Sequence[float], *, digits: int = 8) -> str:
    """Format ``c0 + c1 q^-1 + ...`` (zero coefficients after the first are left out)."""
    terms: list[str] = []
    for i, c in enumerate(coefficients):
        if i and c == 0.0:
            continue
        power = "" if i == 0 else (" q^-1" if i == 1 else f" q^-{i}")
        text = f"{abs(c):.{digits}g}{power}"
        if not terms:
            terms.append(f"-{text}" if c < 0 else text)
        else:
            terms.append(f"{'-' if c < 0 else '+'} {text}")
    return " ".join(terms) if terms else "0"


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _method_table(summary: Mapping[str, Any]) -> list[str]:
    model = summary["model"]
    d = int(model["delay"])
    rows = [c for c in summary["candidates"] if c["delay"] == d]
    threshold = next((c["threshold"] for c in rows if c["threshold"] is not None), None)
    lines = [f"  Table A.1: validation of the methods at d = {d} "
             f"(valid when max |R_N(i)| <= {_fmt(threshold, '.4f')})",
             f"    {'method':<8}{'R(0)':>12}{'max|R_N|':>10}{'valid':>7}{'passes':>8}"]
    for c in rows:
        label = METHOD_LABELS.get(c["method"], c["method"])
        if c["failure"] is not None:
            lines.append(f"    {label:<8}{'-':>12}{'-':>10}{'-':>7}{'-':>8}  {c['failure']}")
            continue
        mark = "  <- selected" if c["selected"] else ""
        lines.append(f"    {label:<8}{_fmt(c['r0'], '12.4e')}{_fmt(c['rn_max'], '10.4f')}"
                     f"{'yes' if c['passed'] else 'no':>7}{c['passes']:>8}{mark}")
    return lines


def _rank(candidate: Mapping[str, Any]) -> tuple[bool, float, float]:
    """Table A.1 ranking of a candidate summary: failures last, then (max |R_N|, R(0))."""
    if candidate["failure"] is not None or candidate["rn_max"] is None:
        return (True, math.inf, math.inf)
    return (False, float(candidate["rn_max"]), float(candidate["r0"] or 0.0))


def _delay_table(summary: Mapping[str, Any]) -> list[str]:
    best: dict[int, Mapping[str, Any]] = {}
    for c in summary["candidates"]:
        known = best.get(c["delay"])
        if known is None or _rank(c) < _rank(known):
            best[c["delay"]] = c
    if len(best) < 2:
        return []
    admissible = set(summary["admissible_delays"])
    lines = ["  delay search (best method per delay):"]
    for d, c in sorted(best.items()):
        label = METHOD_LABELS.get(c["method"], c["method"])
        note = "admissible" if d in admissible else ""
        lines.append(f"    d = {d}: {label:<8}{_fmt(c['r0'], '12.4e')}"
                     f"{_fmt(c['rn_max'], '10.4f')}  {note}")
    return lines


def format_tables(axis: str, summary: Mapping[str, Any]) -> str:
    """Return Tables A.1 and A.2 of one identified axis (from :func:`summarize` data)."""
    model = summary["model"]
    d = int(model["delay"])
    label = METHOD_LABELS.get(model["method"], model["method"])
    lines = [f"axis {axis}: y/u = q^-{d} B/A [mm/V], {model['method']} selected, "
             f"N = {summary['n_samples']} samples, Ts = {model['ts']:g} s",
             *_method_table(summary), *_delay_table(summary),
             f"  Table A.2: identified model ({label}, d = {d})",
             f"    A  = {polynomial_text(model['a'])}",
             f"    A1 = {polynomial_text(summary['a1'])}   (A = A1 (1 - q^-1))",
             f"    B  = {polynomial_text(model['b'])}"]
    if summary.get("uncertainty"):
        lines.append("  uncertainty (output-error covariance from the record):")
        lines += ModelUncertainty.from_dict(summary["uncertainty"]).lines()
    return "\n".join(lines)
