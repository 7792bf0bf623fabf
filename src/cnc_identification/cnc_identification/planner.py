r"""Experiment planner: the shortest closed-loop PRBS experiment that reaches an accuracy.

For a prior model of the axis (its current model, or Table A.2), the measurement noise σ
and the limits, every candidate design -- the gain :math:`K_p` of the identification loop,
the PRBS register length n and clock divider p, its amplitude a and length N -- is judged
by the Cramér-Rao bound of the direct output-error model (:mod:`.output_error`):

.. math::

    \sigma_i = \sqrt{[\mathcal I^{-1}]_{ii}}, \qquad
    \mathcal I = \frac{1}{\sigma^2}\sum_k \psi(k)\psi(k)^T

with ψ computed on the noise-free closed-loop simulation of the design on the prior
(the offset and the first :data:`.output_error.DEFAULT_SKIP` samples treated as the
estimator does). The bound scales exactly with σ / a (the loop is linear) and close to
:math:`1/\sqrt N` for whole PRBS periods, so each (Kp, n, p) is evaluated once per length.

**Request.** Every coefficient within ``accuracy`` at :data:`N_SIGMA` standard deviations,
relative for the coefficients above 5 % of their polynomial's largest, absolute against it
for the small ones (:func:`.uncertainty.coefficient_scale`).

**Amplitude.** The largest amplitude the limits admit (the experiment's own admissibility
rule :func:`.experiment.check_plan`: a step of 2a gives a following error 2a and a command
2 Kp a; the travel: a times the largest excursion of the unit-amplitude response; the drive's
linear range: a times the largest command change :math:`\max_k|u(k) - u(k-1)|` of the
unit-amplitude response must stay below ``max_command_step``).

**Bias, not only variance.** The bound is the spread of an *unbiased* estimate; the
planned model is only as good as the record is linear and of the model's structure. Three
sources of bias were measured on the physical drive (its exact sampled linearization is of
order 4, with a small q^-2 term; 0.2 µm noise, 1 µm encoder), against its linearization up
to 50 Hz:

* *Structure.* The best (2, 2) output-error fit to the linearization, noise-free, in the
  identification loop, is within 0.14-0.35 % for every Kp from 0.5 to 4.28 V/mm and every
  PRBS clock (so the loop's frequency weighting does not matter): the (2, 2) structure is
  not what limits the planned experiment.
* *Torque limit.* A command step Δu asks the drive's velocity loop for a torque
  :math:`\beta K_{p,v} g\,\Delta u` at once; beyond its limit (3.9 N m: 1.39 V on X, 1.17 V on
  Y) the drive saturates and the record is no longer linear. The matched-gain design
  (Kp = 4.28 V/mm, ±0.5 mm, steps of 4.3 V) gives 118-127 % (frictionless), and 0.05 % at
  ±0.12 mm (1.03 V); Kp = 2.14 at ±0.3 mm (1.28 V) is fine on X (0.05 %) and 20 % on Y.
  ``max_command_step`` is that linear range (``cnc identify`` derives it from the drive's
  parameters); by default it is unlimited (a linear plant).
* *Friction.* A drive with Coulomb friction sticks at reversals: ±0.1 mm gives 15-19 %,
  ±0.5 mm 3-5 % -- with the PRBS clocked every 2 or 3 samples; clocked every sample the
  axis reverses so often that ±0.5 mm still gives 4-6.5 %. ``min_amplitude`` (mm) and
  ``min_divider`` set the floors the design must reach (defaults: none). A velocity offset
  under the PRBS that keeps the axis from ever reversing would remove this bias, but it
  must exceed the PRBS's own peak velocity for the whole record: every plan states the
  travel it would need (:attr:`Plan.reversal_free_travel`, hundreds of millimetres for a
  ±0.5 mm PRBS of several seconds against a travel limit of 2 mm), so the offset is not
  built; the amplitude and clock floors are the friction measure.

**Choice.** Among the designs whose bound meets the request within the duration limit, the
shortest N (then the smaller bound) wins. The variance decides among the designs; the bias
limits above decide which designs are candidates. When none does, the plan says which limit makes
the request impossible and the best accuracy reachable within the limits.

**Presets.** ``thesis``: the experiment of section A.6 (Kp = 1 V/mm, n = 9, p = 2,
±0.1 mm, N = 4000), judged but not changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import signal

from .errors import ConfigurationError
from .experiment import SafetyLimits
from .output_error import DEFAULT_SKIP, sensitivities
from .polynomials import FloatArray
from .prbs import prbs, prbs_period
from .uncertainty import N_SIGMA, coefficient_names, coefficient_scale

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from .plan import ExperimentSettings

__all__ = [
    "PRESETS",
    "Design",
    "Plan",
    "PlanLimits",
    "Prior",
    "judge",
    "plan_experiment",
    "predicted_std",
    "reversal_free_travel",
]

#: Loop gains K = Kp Kv [1/s] of the matched candidates (besides the thesis's Kp = 1 V/mm).
LOOP_GAINS = (25.0, 50.0, 100.0)
BITS = (7, 8, 9, 10, 11)
DIVIDERS = (1, 2, 3)


@dataclass(frozen=True)
class Prior:
    """Prior model y/u = q^-d B/(A1 (1 - q^-1)) the plan is computed on.

    Attributes:
        a1: (1, a_1, .., a_nA).
        b: (b_0, .., b_nB) [mm/V].
        delay: d [samples].
        ts: Sampling period [s].
    """

    a1: tuple[float, ...]
    b: tuple[float, ...]
    delay: int
    ts: float = 1e-3

    @classmethod
    def from_model(cls, a: Sequence[float], b: Sequence[float], delay: int, *,
                   orders: tuple[int, int] = (2, 2), ts: float = 1e-3) -> Prior:
        """From A (with the integrator) and B; B is cut or padded to nB + 1 coefficients."""
        quotient, remainder = np.polydiv(np.asarray(a, dtype=np.float64), [1.0, -1.0])
        if np.max(np.abs(remainder)) > 1e-9:
            raise ConfigurationError("A(1) of the prior model", float(np.sum(a)), 0.0,
                                     relation="differs from the required",
                                     hint="the axis model must contain the integrator")
        n_a, n_b = orders
        a1 = np.zeros(n_a + 1)
        a1[: min(quotient.size, n_a + 1)] = quotient[: n_a + 1]
        bb = np.zeros(n_b + 1)
        bb[: min(len(b), n_b + 1)] = np.asarray(b, dtype=np.float64)[: n_b + 1]
        return cls(tuple(float(x) for x in a1), tuple(float(x) for x in bb), int(delay),
                   float(ts))

    @property
    def n_a(self) -> int:
        """Degree of A1."""
        return len(self.a1) - 1

    @property
    def theta(self) -> FloatArray:
        """[a_1 .. a_nA, b_0 .. b_nB]."""
        return np.concatenate([self.a1[1:], self.b])

    @property
    def a(self) -> FloatArray:
        """A = A1 (1 - q^-1)."""
        return np.convolve(self.a1, [1.0, -1.0])

    @property
    def velocity_gain(self) -> float:
        """Kv = B(1) / (A1(1) Ts) [mm/s/V]."""
        return float(np.sum(self.b) / (np.sum(self.a1) * self.ts))


@dataclass(frozen=True)
class PlanLimits:
    """Limits of the planned experiment.

    Attributes:
        max_excursion: Largest |y - y(0)| [mm] (travel).
        max_following_error: Largest |r - y| [mm].
        max_command: Largest |u| [V].
        max_duration: Largest PRBS duration N Ts per axis [s].
        min_amplitude: Smallest admissible PRBS amplitude [mm] (friction floor; 0: none).
        max_command_step: Largest command change between two samples [V] the drive follows
            linearly (its torque or current limit over its torque per volt; inf: none).
        min_divider: Smallest PRBS clock divider p (friction floor; 1: none).
    """

    max_excursion: float = 2.0
    max_following_error: float = 1.0
    max_command: float = 10.0
    max_duration: float = 60.0
    min_amplitude: float = 0.0
    max_command_step: float = math.inf
    min_divider: int = 1

    def __post_init__(self) -> None:
        """Positive finite limits."""
        for name in ("max_excursion", "max_following_error", "max_command", "max_duration"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ConfigurationError(f"plan limit {name}", value, "> 0")
        if not math.isfinite(self.min_amplitude) or self.min_amplitude < 0.0:
            raise ConfigurationError("plan limit min_amplitude", self.min_amplitude, ">= 0",
                                     unit="mm")
        if not self.max_command_step > 0.0:  # inf allowed, NaN refused
            raise ConfigurationError("plan limit max_command_step", self.max_command_step,
                                     "> 0", unit="V")
        if self.min_divider < 1:
            raise ConfigurationError("plan limit min_divider", self.min_divider, ">= 1")

    @property
    def safety(self) -> SafetyLimits:
        """The abort limits of the run."""
        return SafetyLimits(max_following_error=self.max_following_error,
                            max_command=self.max_command, max_excursion=self.max_excursion)


@dataclass(frozen=True)
class Design:
    """One candidate experiment (the ExperimentSettings fields the plan chooses)."""

    kp: float
    bits: int
    divider: int
    amplitude: float
    length: int

    def settings(self, base: ExperimentSettings, limits: PlanLimits) -> ExperimentSettings:
        """``base`` with this design and the plan's limits."""
        return replace(base, kp=self.kp, bits=self.bits, divider=self.divider,
                       amplitude=self.amplitude, length=self.length, limits=limits.safety)


PRESETS: dict[str, Design] = {
    "thesis": Design(kp=1.0, bits=9, divider=2, amplitude=0.1, length=4000),
}


@dataclass(frozen=True)
class Plan:
    """The planner's answer (one design for every planned axis).

    Attributes:
        design: The chosen experiment (the best reachable one when infeasible).
        feasible: Whether it meets the requested accuracy on every axis.
        accuracy: The request (fraction, at ``n_sigma``).
        n_sigma: Standard deviations of the request.
        std: Predicted standard deviations of θ per axis (Cramér-Rao bound).
        relative_std: The same as accuracy fractions.
        noise_std: σ of the measurement noise used [mm].
        duration: PRBS duration N Ts per axis [s].
        amplitude_limit: The limit that sets the amplitude ("following error", ...).
        reason: Why the request is impossible ("" when feasible).
        names: Coefficient names.
        candidates: Designs evaluated.
        reversal_free_travel: Per axis, the travel [mm] a constant-velocity offset under
            the design's PRBS would need so that the axis never reverses
            (:func:`reversal_free_travel`; not used: it exceeds any practical travel limit).
        max_excursion: The travel limit of the plan [mm].
    """

    design: Design
    feasible: bool
    accuracy: float
    n_sigma: float
    std: dict[str, tuple[float, ...]]
    relative_std: dict[str, tuple[float, ...]]
    noise_std: float
    duration: float
    amplitude_limit: str
    reason: str
    names: tuple[str, ...]
    candidates: int
    reversal_free_travel: dict[str, float] = field(default_factory=dict)
    max_excursion: float = math.inf

    @property
    def worst(self) -> float:
        """Largest predicted n_sigma accuracy of any coefficient of any axis (fraction)."""
        return self.n_sigma * max(max(r) for r in self.relative_std.values())

    def to_dict(self) -> dict[str, Any]:
        """Plain data for the results file."""
        d = self.design
        return {"feasible": self.feasible, "accuracy": self.accuracy, "n_sigma": self.n_sigma,
                "kp": d.kp, "bits": d.bits, "divider": d.divider, "amplitude": d.amplitude,
                "length": d.length, "duration_s": self.duration,
                "amplitude_limit": self.amplitude_limit, "reason": self.reason,
                "noise_std_mm": self.noise_std, "names": list(self.names),
                "std": {a: list(v) for a, v in self.std.items()},
                "relative_std": {a: list(v) for a, v in self.relative_std.items()},
                "predicted_worst": self.worst,
                "reversal_free_travel_mm": dict(self.reversal_free_travel)}

    def lines(self) -> list[str]:
        """Human-readable plan with the predicted standard deviations."""
        d = self.design
        head = "plan" if self.feasible else "best reachable plan (request impossible)"
        out = [f"{head}: Kp = {d.kp:.4g} V/mm, PRBS n = {d.bits}, p = {d.divider}, "
               f"+-{d.amplitude:.4g} mm, N = {d.length} samples ({self.duration:.2f} s per "
               f"axis); amplitude set by the {self.amplitude_limit}"]
        for axis, rel in self.relative_std.items():
            out.append(f"  axis {axis} predicted ({self.n_sigma:g} sigma, noise "
                       f"{1e3 * self.noise_std:.3g} um): "
                       + ", ".join(f"{n} {100 * self.n_sigma * r:.2f} %"
                                   for n, r in zip(self.names, rel, strict=True)))
        if self.reversal_free_travel:
            travel = max(self.reversal_free_travel.values())
            out.append(f"  friction: the amplitude and the PRBS clock are the friction measure; "
                       f"a velocity offset keeping the axis from reversing would need "
                       f"{travel:.4g} mm of travel (limit {self.max_excursion:g} mm)")
        if not self.feasible:
            out.append(f"  {self.reason}")
        return out

    def at_noise(self, noise_std: float) -> Plan:
        """The same design judged at another noise level (the bound scales with σ exactly).

        For a noise measured at standstill before the experiment.
        """
        if not noise_std > 0.0:
            raise ConfigurationError("measurement noise sigma", noise_std, "> 0", unit="mm")
        k = noise_std / self.noise_std
        std = {a: tuple(k * x for x in v) for a, v in self.std.items()}
        rel = {a: tuple(k * x for x in v) for a, v in self.relative_std.items()}
        worst = self.n_sigma * max(max(r) for r in rel.values())
        reason = "" if worst <= self.accuracy else (
            f"at the noise {1e3 * noise_std:.3g} um the design reaches {100 * worst:.3g} %, "
            f"not {100 * self.accuracy:.3g} %")
        return replace(self, std=std, relative_std=rel, noise_std=noise_std,
                       feasible=worst <= self.accuracy, reason=reason)


def predicted_std(prior: Prior, design: Design, *, noise_std: float,
                  skip: int = DEFAULT_SKIP, offset: bool = True) -> FloatArray:
    """Cramér-Rao standard deviations of θ for ``design`` on ``prior``.

    Args:
        prior: The prior model.
        design: The experiment.
        noise_std: σ of the measurement noise [mm].
        skip: Samples left out at the start (as the estimator does).
        offset: Whether the start position is estimated too (as the estimator does).
    """
    if not noise_std > 0.0:
        raise ConfigurationError("measurement noise sigma", noise_std, "> 0", unit="mm")
    u, _ = _response(prior, design)
    psi = sensitivities(prior.theta, u, n_a=prior.n_a, delay=prior.delay)
    columns = [psi, np.ones((psi.shape[0], 1))] if offset else [psi]
    jac = np.column_stack(columns)[int(skip):]
    cov = noise_std**2 * np.linalg.inv(jac.T @ jac)
    return np.sqrt(np.diag(cov)[: prior.theta.size])


def reversal_free_travel(prior: Prior, design: Design) -> float:
    r"""Travel [mm] of a velocity offset :math:`v_0` that keeps the axis from reversing.

    The axis moves at :math:`v_0 + \dot y_{PRBS}`; it never reverses when
    :math:`v_0 \ge \max_k |y(k) - y(k-1)| / T_s` of the design's response on the prior
    (the PRBS is symmetric), so the record needs :math:`v_0 N T_s` plus the span of the
    PRBS response.
    """
    _, y = _response(prior, design)
    speed = float(np.max(np.abs(np.diff(y)))) / prior.ts
    return speed * design.length * prior.ts + float(np.ptp(y))


def _response(prior: Prior, design: Design) -> tuple[FloatArray, FloatArray]:
    r"""Noise-free u [V] and y [mm] of the design's closed loop on the prior.

    :math:`y = K_p q^{-d}B / (A + K_p q^{-d} B)\, r` and :math:`u = K_p (r - y)` from rest
    (the same loop as :func:`.experiment.simulate_closed_loop_experiment`, by lfilter).
    """
    r = prbs(design.bits, divider=design.divider, amplitude=design.amplitude,
             length=design.length)
    num, den = _closed_loop(prior, design.kp)
    y = np.asarray(signal.lfilter(num, den, r), dtype=np.float64)
    return design.kp * (r - y), y


def _closed_loop(prior: Prior, kp: float) -> tuple[FloatArray, FloatArray]:
    """Numerator Kp q^-d B and denominator A + Kp q^-d B of the P loop."""
    b = kp * np.concatenate([np.zeros(prior.delay), prior.b])
    a = prior.a
    size = max(a.size, b.size)
    return np.pad(b, (0, size - b.size)), np.pad(a, (0, size - a.size)) + np.pad(
        b, (0, size - b.size))


def _stable_loop(prior: Prior, kp: float) -> bool:
    """Whether the P loop A + Kp q^-d B is stable on the prior."""
    return bool(np.max(np.abs(np.roots(_closed_loop(prior, kp)[1]))) < 1.0)


def _gains(prior: Prior) -> list[float]:
    """Candidate Kp [V/mm]: the thesis's 1 V/mm and the matched loop gains (stable ones)."""
    kv = prior.velocity_gain
    gains = [1.0] + [k / kv for k in LOOP_GAINS if kv > 0.0]
    return [kp for kp in gains if _stable_loop(prior, kp)]


def _max_amplitude(prior: Prior, kp: float, bits: int, divider: int,
                   limits: PlanLimits) -> tuple[float, str]:
    """Largest admissible amplitude [mm] and the limit that sets it."""
    unit = Design(kp, bits, divider, 1.0, max(prbs_period(bits, divider=divider), 200))
    u, y = _response(prior, unit)
    bounds = {"following error": limits.max_following_error / 2.0,
              "command": limits.max_command / (2.0 * kp),
              "travel": limits.max_excursion / max(float(np.max(np.abs(y))), 1e-12),
              "drive's linear range (command step)":
                  limits.max_command_step / max(float(np.max(np.abs(np.diff(u)))), 1e-12)}
    name = min(bounds, key=lambda k: bounds[k])
    return math.floor(bounds[name] * 0.999 * 1e4) / 1e4, name  # 0.1 um below the limit


@dataclass(frozen=True)
class _Candidate:
    design: Design
    std: dict[str, FloatArray]
    relative: dict[str, FloatArray]
    amplitude_limit: str

    @property
    def worst(self) -> float:
        return max(float(np.max(r)) for r in self.relative.values())


def _evaluate(priors: Mapping[str, Prior], design: Design, *, noise_std: float,
              limit: str) -> _Candidate:
    """The exact bound of one design (its own simulation) on every axis."""
    std = {a: predicted_std(p, design, noise_std=noise_std) for a, p in priors.items()}
    return _Candidate(design, std, {a: std[a] / coefficient_scale(p.theta, n_a=p.n_a)
                                    for a, p in priors.items()}, limit)


class _Information:
    r"""Fisher information of whole PRBS periods at unit amplitude and unit noise.

    After the loop's transient the response is periodic, so the information of m periods
    is :math:`\mathcal I_2 + (m - 2)(\mathcal I_3 - \mathcal I_2)` (up to the decay of the
    transient within the first two periods); with amplitude a and noise σ it is multiplied
    by :math:`a^2/\sigma^2`. The offset is a parameter, as in the estimator.
    """

    def __init__(self, prior: Prior, kp: float, bits: int, divider: int) -> None:
        """Simulate three periods of the unit-amplitude design."""
        self.period = prbs_period(bits, divider=divider)
        self.n = prior.theta.size
        self.scale = coefficient_scale(prior.theta, n_a=prior.n_a)
        unit = Design(kp, bits, divider, 1.0, 3 * self.period + DEFAULT_SKIP)
        u, _ = _response(prior, unit)
        psi = sensitivities(prior.theta, u, n_a=prior.n_a, delay=prior.delay)
        jac = np.column_stack([psi, np.ones(psi.shape[0])])[DEFAULT_SKIP:]
        self.two = jac[: 2 * self.period].T @ jac[: 2 * self.period]
        self.step = jac[2 * self.period:].T @ jac[2 * self.period:]

    def std(self, periods: int, *, amplitude: float, noise_std: float) -> FloatArray:
        """Bound of θ for ``periods`` >= 2 whole periods."""
        info = (self.two + (periods - 2) * self.step) * (amplitude / noise_std) ** 2
        return np.asarray(np.sqrt(np.diag(np.linalg.inv(info))[: self.n]), dtype=np.float64)


def _shortest(priors: Mapping[str, Prior], base: Design, *, accuracy: float, n_sigma: float,
              noise_std: float, max_length: int, limit: str
              ) -> tuple[_Candidate | None, _Candidate | None]:
    """(shortest design meeting the request on every axis, or None; the longest one)."""
    infos = {a: _Information(p, base.kp, base.bits, base.divider) for a, p in priors.items()}
    period = prbs_period(base.bits, divider=base.divider)
    most = max_length // period
    if most < 2:
        return None, None

    def candidate(periods: int) -> _Candidate:
        std = {a: i.std(periods, amplitude=base.amplitude, noise_std=noise_std)
               for a, i in infos.items()}
        return _Candidate(replace(base, length=periods * period + DEFAULT_SKIP), std,
                          {a: std[a] / infos[a].scale for a in infos}, limit)

    longest = candidate(most)
    if n_sigma * longest.worst > accuracy:
        return None, longest
    low, high = 2, most  # the bound decreases with the number of periods
    while low < high:
        mid = (low + high) // 2
        if n_sigma * candidate(mid).worst <= accuracy:
            high = mid
        else:
            low = mid + 1
    return candidate(low), longest


def _designs(priors: Mapping[str, Prior], limits: PlanLimits
             ) -> tuple[list[tuple[Design, str]], str]:
    """Admissible (Kp, n, p, largest amplitude) designs, and why others were dropped."""
    gains = sorted({round(kp, 6) for p in priors.values() for kp in _gains(p)})
    gains = [kp for kp in gains if all(_stable_loop(p, kp) for p in priors.values())]
    out, dropped, largest_dropped = [], "", -1.0
    if limits.min_divider > max(DIVIDERS):
        dropped = (f"the friction floor min_divider {limits.min_divider} exceeds the largest "
                   f"candidate divider {max(DIVIDERS)}")
    for kp in gains:
        for bits in BITS:
            for divider in (p for p in DIVIDERS if p >= limits.min_divider):
                found = [_max_amplitude(p, kp, bits, divider, limits) for p in priors.values()]
                amplitude, limit = min(found)
                if amplitude < limits.min_amplitude:
                    if amplitude > largest_dropped:  # name the closest miss
                        largest_dropped = amplitude
                        dropped = (f"the {limit} limit allows at most +-{amplitude:.4g} mm "
                                   f"(Kp = {kp:.4g} V/mm), below the friction floor "
                                   f"{limits.min_amplitude:.4g} mm")
                    continue
                out.append((Design(kp, bits, divider, amplitude, 0), limit))
    return out, dropped


def plan_experiment(priors: Prior | Mapping[str, Prior], *, accuracy: float,
                    noise_std: float, limits: PlanLimits | None = None,
                    n_sigma: float = N_SIGMA) -> Plan:
    """Choose the shortest experiment whose bound meets ``accuracy`` (see the module doc).

    Args:
        priors: Prior model of the axis, or of every axis by name (one common design).
        accuracy: Requested accuracy of every coefficient (fraction, e.g. 0.01) at
            ``n_sigma`` standard deviations.
        noise_std: σ of the measurement noise [mm].
        limits: Travel, following error, command, duration, amplitude floor.
        n_sigma: Standard deviations of the request.

    Returns:
        The plan (``feasible`` False: the best reachable design and the reason).

    Raises:
        ConfigurationError: A non-positive accuracy or noise, or no admissible design.
    """
    models = {"": priors} if isinstance(priors, Prior) else dict(priors)
    lim = PlanLimits() if limits is None else limits
    if not 0.0 < accuracy < 1.0:
        raise ConfigurationError("requested accuracy", accuracy, "(0, 1)")
    if not noise_std > 0.0:
        raise ConfigurationError("measurement noise sigma", noise_std, "> 0", unit="mm")
    ts = next(iter(models.values())).ts
    max_length = round(lim.max_duration / ts) - DEFAULT_SKIP
    designs, dropped = _designs(models, lim)
    best: _Candidate | None = None
    fallback: _Candidate | None = None
    for base, limit in designs:
        cand, longest = _shortest(models, base, accuracy=accuracy, n_sigma=n_sigma,
                                  noise_std=noise_std, max_length=max_length, limit=limit)
        if cand is not None and (best is None or _key(cand) < _key(best)):
            best = cand
        if longest is not None and (fallback is None or longest.worst < fallback.worst):
            fallback = longest
    if best is not None:
        return _plan(best, models, feasible=True, accuracy=accuracy, n_sigma=n_sigma,
                     noise_std=noise_std, reason="", count=len(designs),
                     max_excursion=lim.max_excursion)
    if fallback is None:
        raise ConfigurationError("number of admissible designs", 0, ">= 1", relation="must be",
                                 hint=dropped or "the limits admit no experiment")
    reached = n_sigma * fallback.worst
    reason = (f"{100 * accuracy:.3g} % is not reachable: within the duration limit "
              f"{lim.max_duration:g} s and the {fallback.amplitude_limit} limit (amplitude "
              f"+-{fallback.design.amplitude:.4g} mm) the best is {100 * reached:.3g} %")
    return _plan(fallback, models, feasible=False, accuracy=accuracy, n_sigma=n_sigma,
                 noise_std=noise_std, reason=reason, count=len(designs),
                 max_excursion=lim.max_excursion)


def _key(cand: _Candidate) -> tuple[int, float]:
    return cand.design.length, cand.worst


def _plan(cand: _Candidate, priors: Mapping[str, Prior], *, feasible: bool, accuracy: float,
          n_sigma: float, noise_std: float, reason: str, count: int,
          max_excursion: float = math.inf) -> Plan:
    prior = next(iter(priors.values()))
    travel = {a: reversal_free_travel(p, cand.design) for a, p in priors.items()}
    return Plan(reversal_free_travel=travel, max_excursion=max_excursion,
                design=cand.design, feasible=feasible, accuracy=accuracy, n_sigma=n_sigma,
                std={a: tuple(float(x) for x in v) for a, v in cand.std.items()},
                relative_std={a: tuple(float(x) for x in v) for a, v in cand.relative.items()},
                noise_std=noise_std, duration=cand.design.length * prior.ts,
                amplitude_limit=cand.amplitude_limit, reason=reason,
                names=coefficient_names(prior.n_a, len(prior.b) - 1), candidates=count)


def judge(priors: Prior | Mapping[str, Prior], design: Design, *, accuracy: float,
          noise_std: float, n_sigma: float = N_SIGMA) -> Plan:
    """The bound of a given design (e.g. a preset) against the request."""
    models = {"": priors} if isinstance(priors, Prior) else dict(priors)
    cand = _evaluate(models, design, noise_std=noise_std, limit="preset")
    worst = n_sigma * cand.worst
    reason = "" if worst <= accuracy else (
        f"the design reaches {100 * worst:.3g} %, not {100 * accuracy:.3g} %")
    return _plan(cand, models, feasible=worst <= accuracy, accuracy=accuracy, n_sigma=n_sigma,
                 noise_std=noise_std, reason=reason, count=1)
