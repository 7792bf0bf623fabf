r"""Top level: identify one axis from a closed-loop PRBS record (thesis Appendix A).

Pipeline (sections A.4, A.3, A.5, A.6):

1. pre-process (:func:`.preprocess.preprocess`): :math:`y' = (1-q^{-1})y`, scaling alpha,
   equivalent controller :math:`R/\alpha, S(1-q^{-1}), T(1-q^{-1})`;
2. for every delay d of the search range and every method (CLOE, F-CLOE, AF-CLOE,
   X-CLOE) estimate :math:`A_1, B_1` (:func:`.cloe.estimate`) and validate the frozen
   model in closed loop (:func:`.validation.validate`);
3. rank the methods of one delay as Table A.1: lowest :math:`\max_i|R_N(i)|`, then
   lowest R(0) (candidates whose estimate diverged/was unstable are ranked last);
4. select the delay (:func:`select_delay`): a delay is *admissible* when its best model
   passes the validation test :math:`|R_N(i)| \le \beta/\sqrt N` **and** its leading
   coefficient is not negligible, :math:`|\hat b_0| \ge \gamma \max_j |\hat b_j|`
   (gamma = 0.15, Landau & Zito, "Digital Control Systems", delay selection: a negligible
   leading coefficient means the plant has at least one more sample of delay). Among the
   admissible delays the Table A.1 ranking decides; if none is admissible, the delays
   passing validation, and then all delays, are ranked the same way. (Validation alone
   separates d = 3 from d = 2 on the X axis of Table A.2, whose b2 is 16 % of b0, but not
   on the Y axis, whose b2 is 1.8 % of b0: with d = 2 the estimated :math:`b_0 \approx 0`
   and the fit is statistically as good; the leading-coefficient rule settles it.)
5. post-process the selected estimate: :math:`B = B_1/\alpha`, :math:`A = A_1(1-q^{-1})`.
6. with ``refine`` (the planned experiments): refine the best model of *every* delay with
   the output-error criterion (:func:`.output_error.refine_output_error`) and keep the delay
   whose refined model leaves the smallest residual -- the maximum-likelihood choice, since
   every delay has the same number of coefficients (:func:`select_refined`). The validation
   rule of step 4 is a whiteness test: on a long, strongly excited record its threshold
   :math:`\beta/\sqrt N` is so tight that any small structure error fails it for every
   delay, and the fallback ranking by :math:`\max|R_N|` can then pick a delay whose
   residual is far larger (measured on the physical drive, frictionless, Kp = 4.28 V/mm,
   ±0.5 mm, N = 7445: no delay passes, the ranking picks d = 4 with R(0) 300 times that of
   d = 3 and a frequency response 6-8 % off the drive's linearization; the refined residuals
   are 14-16 µm at d = 4, 0.5-0.7 µm at d = 3 and 0.35 µm, the noise level, at d = 2,
   whose model is within 0.04 % up to 50 Hz: the drive's delay of 1.55-1.69 ms leaves a
   small q^-2 term).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .cloe import (
    ALL_METHODS,
    Estimate,
    GainReset,
    Kernel,
    Method,
    check_structure,
    estimate,
)
from .errors import (
    ConfigurationError,
    IdentificationError,
    PredictorDivergedError,
    UnstableEstimateError,
)
from .model import DiscreteModel, RSTController
from .output_error import output_error_covariance, refine_output_error
from .paa import AdaptationGain
from .polynomials import as_tuple
from .preprocess import MIN_QUANTIZATION_STEPS, IdentificationData, postprocess, preprocess
from .uncertainty import ModelUncertainty, uncertainty_from_fit
from .validation import BETA_97, ValidationResult, validate

if TYPE_CHECKING:
    from collections.abc import Iterable, Sequence

    from numpy.typing import ArrayLike

#: gamma of the negligible-leading-coefficient rule of the delay selection.
NEGLIGIBLE_LEADING = 0.15


@dataclass(frozen=True)
class EstimationOptions:
    """Settings shared by every (method, delay) run; see :func:`.cloe.estimate`.

    Attributes:
        orders: (nA, nB).
        passes: Maximum passes per method.
        tolerance: Relative parameter change that ends the passes.
        gain: PAA gain settings (None: decreasing gain, F(0) = 1000 I).
        reset: Gain re-initialisation between passes.
        reset_factor: κ of the scaled reset.
        noise_order: X-CLOE nH (None: degree of the closed-loop polynomial).
        require_stable: Reject estimates with an unstable :math:`A_1`.
        min_samples_per_parameter: Data-length requirement.
        beta: Confidence coefficient of the validation test.
        kernel: Per-sample loop of the estimators ("compiled" or the "python" reference).
        refine: Finish the selected model with the output-error (maximum-likelihood)
            Gauss-Newton refinement of :mod:`.output_error`, which reaches the Cramér-Rao
            bound (off: the CLOE-family model as selected, the thesis's procedure).
    """

    orders: tuple[int, int] = (2, 2)
    passes: int = 12
    tolerance: float = 1e-4
    gain: AdaptationGain | None = None
    reset: GainReset = GainReset.SCALED
    reset_factor: float = 10.0
    noise_order: int | None = None
    require_stable: bool = True
    min_samples_per_parameter: int = 50
    beta: float = BETA_97
    kernel: Kernel = Kernel.COMPILED
    refine: bool = False


@dataclass(frozen=True)
class CandidateResult:
    """One (method, delay) run with its validation statistics or its failure.

    Attributes:
        method: Method name.
        delay: Delay d [samples].
        estimate: The estimate (None if it failed).
        validation: Closed-loop validation (None if it failed).
        failure: Message of the domain error that rejected the candidate (else None).
        error: That error itself (for re-raising).
    """

    method: str
    delay: int
    estimate: Estimate | None = None
    validation: ValidationResult | None = None
    failure: str | None = None
    error: UnstableEstimateError | None = field(default=None, compare=False, repr=False)

    @property
    def ok(self) -> bool:
        """Whether an estimate and its validation exist."""
        return self.validation is not None and self.estimate is not None

    @property
    def sort_key(self) -> tuple[bool, float, float]:
        """Table A.1 ranking: failures last, then (max |R_N|, R(0))."""
        if self.validation is None:
            return (True, float("inf"), float("inf"))
        return (False, *self.validation.sort_key)

    def leading_ratio(self) -> float:
        r""":math:`|\hat b_0| / \max_j |\hat b_j|` (NaN without an estimate)."""
        if self.estimate is None:
            return float("nan")
        b1 = np.abs(np.asarray(self.estimate.b1))
        top = float(np.max(b1))
        return float(b1[0] / top) if top > 0.0 else 0.0


@dataclass(frozen=True)
class DelaySelection:
    """Result of the delay search.

    Attributes:
        delay: The selected delay d [samples].
        best: Best candidate (Table A.1 ranking) of the selected delay.
        candidates: Every (method, delay) candidate.
        admissible: Delays whose best model passed validation with a non-negligible b0.
    """

    delay: int
    best: CandidateResult
    candidates: tuple[CandidateResult, ...]
    admissible: tuple[int, ...] = ()

    def best_per_delay(self) -> dict[int, CandidateResult]:
        """Best candidate of each searched delay."""
        return _best_per_delay(self.candidates)


@dataclass(frozen=True)
class IdentificationResult:
    """Selected model and every statistic of the identification.

    Attributes:
        model: The selected open-loop model :math:`q^{-d}B/A` (mm/V).
        selected: The candidate it comes from.
        candidates: All (method, delay) candidates with statistics (Table A.1 per delay).
        delay_selection: The delay search.
        alpha: Scaling factor alpha of pre-processing [V/mm].
        n_samples: Samples used (after alignment).
        uncertainty: Covariance of the model's coefficients (:mod:`.uncertainty`).
    """

    model: DiscreteModel
    selected: CandidateResult
    candidates: tuple[CandidateResult, ...]
    delay_selection: DelaySelection
    alpha: float
    n_samples: int
    data: IdentificationData | None = field(default=None, compare=False, repr=False)
    uncertainty: ModelUncertainty | None = field(default=None, compare=False, repr=False)

    def ranking(self, delay: int | None = None) -> list[CandidateResult]:
        """Candidates of one delay (the selected one by default), best first."""
        d = self.model.delay if delay is None else delay
        return rank_candidates(c for c in self.candidates if c.delay == d)

    def model_for(self, method: Method | str, *, delay: int | None = None) -> DiscreteModel:
        """Post-processed model of another candidate (e.g. to compare methods).

        Raises:
            ConfigurationError: No successful candidate with that method and delay.
        """
        d = self.model.delay if delay is None else delay
        for cand in self.candidates:
            if cand.method == str(method) and cand.delay == d and cand.ok:
                return candidate_model(cand, alpha=self.alpha, ts=self.model.ts)
        raise ConfigurationError("successful candidate", f"{method} at d = {d}", "present",
                                 relation="is not")

    def table(self) -> str:
        """Text table in the layout of Table A.1 (all delays)."""
        lines = [f"{'d':>2} {'method':<7} {'R(0)':>11} {'RN(max)':>9} {'pass':>5} "
                 f"{'passes':>6}  note"]
        for cand in sorted(self.candidates, key=lambda c: (c.delay, c.method)):
            if cand.validation is None or cand.estimate is None:
                lines.append(f"{cand.delay:>2} {cand.method:<7} {'-':>11} {'-':>9} {'-':>5} "
                             f"{'-':>6}  {cand.failure}")
                continue
            v = cand.validation
            mark = "selected" if cand == self.selected else ""
            lines.append(f"{cand.delay:>2} {cand.method:<7} {v.r0:>11.4e} {v.rn_max:>9.4f} "
                         f"{'yes' if v.passed else 'no':>5} {cand.estimate.passes:>6}  {mark}")
        return "\n".join(lines)


def rank_candidates(candidates: Iterable[CandidateResult]) -> list[CandidateResult]:
    """Sort as Table A.1: lowest max |R_N|, then lowest R(0); failed candidates last."""
    return sorted(candidates, key=lambda c: c.sort_key)


def _best_per_delay(candidates: Iterable[CandidateResult]) -> dict[int, CandidateResult]:
    """Best-ranked candidate of every delay."""
    groups: dict[int, list[CandidateResult]] = {}
    for cand in candidates:
        groups.setdefault(cand.delay, []).append(cand)
    return {d: rank_candidates(group)[0] for d, group in sorted(groups.items())}


def run_candidate(
    data: IdentificationData, method: Method | str, *, delay: int,
    options: EstimationOptions | None = None,
) -> CandidateResult:
    """Estimate and validate one (method, delay); estimate failures are recorded, not raised.

    Raises:
        ConfigurationError, DataTooShortError: Bad settings or data (not candidate-specific).
    """
    opts = EstimationOptions() if options is None else options
    name = str(Method(method))
    try:
        est = _estimate_with_retry(data, name, delay=delay, options=opts)
        val = validate(data, a1=est.a1, b1=est.b1, delay=delay, beta=opts.beta)
    except (UnstableEstimateError, PredictorDivergedError) as exc:
        return CandidateResult(method=name, delay=delay, failure=str(exc), error=exc)
    return CandidateResult(method=name, delay=delay, estimate=est, validation=val)


#: A diverged first try is repeated once with the initial adaptation gain divided by this.
RETRY_GAIN_DIVISOR = 10.0


def _estimate_with_retry(data: IdentificationData, method: str, *, delay: int,
                         options: EstimationOptions) -> Estimate:
    """:func:`.cloe.estimate`; after a predictor divergence once more with a gentler F(0).

    With a large excitation and a high identification gain the first samples of pass 1
    (θ = 0, F(0) = f0 I) can throw the closed-loop predictor far out; a ten times smaller
    f0 avoids that. A second divergence is the candidate's failure.
    """
    gain = AdaptationGain() if options.gain is None else options.gain
    try:
        return _estimate(data, method, delay=delay, options=options, gain=options.gain)
    except PredictorDivergedError:
        gentler = dataclasses.replace(gain, initial_gain=gain.initial_gain / RETRY_GAIN_DIVISOR)
        return _estimate(data, method, delay=delay, options=options, gain=gentler)


def _estimate(data: IdentificationData, method: str, *, delay: int,
              options: EstimationOptions, gain: AdaptationGain | None) -> Estimate:
    opts = options
    return estimate(data, method, orders=opts.orders, delay=delay, gain=gain,
                    passes=opts.passes, tolerance=opts.tolerance, reset=opts.reset,
                    reset_factor=opts.reset_factor, noise_order=opts.noise_order,
                    require_stable=opts.require_stable,
                    min_samples_per_parameter=opts.min_samples_per_parameter,
                    kernel=opts.kernel)


def _admissible(best: CandidateResult, *, negligible: float) -> bool:
    """Validation passed and the leading B coefficient is not negligible."""
    return (best.validation is not None and best.validation.passed
            and best.leading_ratio() >= negligible)


def choose_delay(
    candidates: Sequence[CandidateResult], *, negligible_leading: float = NEGLIGIBLE_LEADING
) -> DelaySelection:
    """Apply the delay rule of the module docstring to finished candidates."""
    best = _best_per_delay(candidates)
    admissible = tuple(d for d, c in best.items() if _admissible(c, negligible=negligible_leading))
    passed = [d for d, c in best.items() if c.validation is not None and c.validation.passed]
    pool = list(admissible) or passed or list(best)
    chosen = min(pool, key=lambda d: best[d].sort_key)
    return DelaySelection(delay=chosen, best=best[chosen], candidates=tuple(candidates),
                          admissible=admissible)


def select_delay(
    data: IdentificationData,
    *,
    delays: Iterable[int] = range(1, 5),
    methods: Iterable[Method | str] = ALL_METHODS,
    options: EstimationOptions | None = None,
    negligible_leading: float = NEGLIGIBLE_LEADING,
) -> DelaySelection:
    """Search the delay d over ``delays`` (default 1..4) and pick it by validation.

    Args:
        data: Pre-processed data.
        delays: Candidate delays [samples], each >= 1.
        methods: Methods run for every delay.
        options: Estimation settings.
        negligible_leading: gamma of the leading-coefficient rule.

    Returns:
        The selection with all candidates.

    Raises:
        ConfigurationError: Empty delay or method list, or bad settings.
        UnstableEstimateError: Every candidate of every delay failed (the error of the
            first candidate is raised; all messages are in its notes).
    """
    opts = EstimationOptions() if options is None else options
    delay_list = sorted({int(d) for d in delays})
    method_list = [str(Method(m)) for m in methods]
    if not delay_list or not method_list:
        raise ConfigurationError("number of delays x methods", len(delay_list) * len(method_list),
                                 ">= 1")
    for d in delay_list:
        check_structure(opts.orders, d)
    candidates = [run_candidate(data, m, delay=d, options=opts)
                  for d in delay_list for m in method_list]
    if not any(c.ok for c in candidates):
        errors = [c.error for c in candidates if c.error is not None]
        for cand in candidates[1:]:
            errors[0].add_note(f"{cand.method}, d = {cand.delay}: {cand.failure}")
        raise errors[0]
    return choose_delay(candidates, negligible_leading=negligible_leading)


def candidate_model(cand: CandidateResult, *, alpha: float, ts: float) -> DiscreteModel:
    """Post-process a successful candidate into an open-loop :class:`DiscreteModel`."""
    if cand.estimate is None or cand.validation is None:
        raise ConfigurationError("candidate", f"{cand.method} d={cand.delay}", "successful",
                                 relation="is not")
    est, val = cand.estimate, cand.validation
    a, b = postprocess(est.a1, est.b1, alpha=alpha)
    return DiscreteModel(
        a=as_tuple(a), b=as_tuple(b), delay=est.delay, ts=ts, method=est.method,
        r0=val.r0, rn_max=val.rn_max, n_samples=val.n_samples, alpha=alpha,
        passed_validation=val.passed, integrator=True, passes=est.passes,
        extra={"rms_position_error_mm": val.rms_position_error, "threshold": val.threshold})


def identify_axis(
    u: ArrayLike,
    y: ArrayLike,
    *,
    ts: float,
    controller: RSTController | None = None,
    reference: ArrayLike | None = None,
    orders: tuple[int, int] = (2, 2),
    delays: Iterable[int] = range(1, 5),
    methods: Iterable[Method | str] = ALL_METHODS,
    passes: int = 12,
    tolerance: float = 1e-4,
    resolution: float | None = None,
    min_quantization_steps: float = MIN_QUANTIZATION_STEPS,
    **settings: Any,
) -> IdentificationResult:
    r"""Identify :math:`y/u = q^{-d}B/A` of one axis from a closed-loop PRBS experiment.

    Args:
        u: Controller output u(k) [V].
        y: Measured position y(k) [mm].
        ts: Sampling period [s].
        controller: RST controller of the experiment (P loop, Kp = 1 V/mm if None).
        reference: Reference r(k) [mm] (optional; checked against the controller).
        orders: (nA, nB) of :math:`A_1` and B.
        delays: Delays d searched [samples] (a single value skips the search).
        methods: Methods compared (default all four).
        passes: Maximum passes per method.
        tolerance: Relative parameter change that ends the passes.
        resolution: Position quantization [mm] (inferred from y if None).
        min_quantization_steps: Minimum span of y' in quantization steps.
        **settings: Further :class:`EstimationOptions` fields (gain, reset, reset_factor,
            noise_order, require_stable, min_samples_per_parameter, beta).

    Returns:
        The selected model and all statistics.

    Raises:
        IdentificationError: A bad experiment (see :mod:`.errors`) or no usable estimate.
    """
    try:
        options = EstimationOptions(orders=orders, passes=passes, tolerance=tolerance,
                                    **settings)
    except TypeError as exc:
        raise ConfigurationError("estimation setting", str(exc), "an EstimationOptions field",
                                 relation="is not") from None
    data = preprocess(u, y, ts=ts, controller=controller, reference=reference,
                      resolution=resolution, min_quantization_steps=min_quantization_steps)
    selection = select_delay(data, delays=delays, methods=methods, options=options)
    if options.refine:
        selection, model, uncertainty = select_refined(selection, u, y, alpha=data.alpha,
                                                       ts=float(ts))
    else:
        model = candidate_model(selection.best, alpha=data.alpha, ts=float(ts))
        model, uncertainty = model_uncertainty(model, u, y, refine=False)
    return IdentificationResult(model=model, selected=selection.best,
                                candidates=selection.candidates, delay_selection=selection,
                                alpha=data.alpha, n_samples=data.n_samples, data=data,
                                uncertainty=uncertainty)


def select_refined(selection: DelaySelection, u: ArrayLike, y: ArrayLike, *, alpha: float,
                   ts: float) -> tuple[DelaySelection, DiscreteModel, ModelUncertainty | None]:
    """Refine the best model of every delay; keep the smallest output-error residual.

    Step 6 of the module docstring. A delay whose refinement fails (record too short,
    singular information) is not a candidate; when every one fails, the validation rule's
    delay stays, unrefined.

    Returns:
        The selection (its ``delay`` and ``best`` replaced), the refined model and its
        uncertainty.
    """
    refined: dict[int, tuple[DiscreteModel, ModelUncertainty]] = {}
    for delay, cand in selection.best_per_delay().items():
        if not cand.ok:
            continue
        model, spread = model_uncertainty(candidate_model(cand, alpha=alpha, ts=ts), u, y,
                                          refine=True)
        if spread is not None:
            refined[delay] = (model, spread)
    if not refined:
        model = candidate_model(selection.best, alpha=alpha, ts=ts)
        return selection, model, None
    delay = min(refined, key=lambda d: refined[d][1].noise_std)
    best = selection.best_per_delay()[delay]
    model, spread = refined[delay]
    return dataclasses.replace(selection, delay=delay, best=best), model, spread


def model_uncertainty(model: DiscreteModel, u: ArrayLike, y: ArrayLike, *, refine: bool
                      ) -> tuple[DiscreteModel, ModelUncertainty | None]:
    """The model's output-error covariance from the record; with ``refine`` the ML model.

    Returns:
        The model (refined, or unchanged) and its uncertainty (None when the record is
        too short for the covariance or the information matrix is singular).
    """
    a1 = np.asarray(model.a1, dtype=np.float64)
    n_a = a1.size - 1
    theta = np.concatenate([a1[1:], np.asarray(model.b, dtype=np.float64)])
    try:
        if refine:
            fit = refine_output_error(theta, u, y, n_a=n_a, delay=model.delay)
        else:
            fit = output_error_covariance(theta, u, y, n_a=n_a, delay=model.delay)
    except (ConfigurationError, np.linalg.LinAlgError):
        return model, None
    if refine:
        model = _with_coefficients(model, fit.theta, n_a=n_a, iterations=fit.iterations)
    return model, uncertainty_from_fit(fit.theta, fit.covariance, n_a=n_a, delay=model.delay,
                                       ts=model.ts, noise_std=fit.noise_std)


def _with_coefficients(model: DiscreteModel, theta: tuple[float, ...], *, n_a: int,
                       iterations: int) -> DiscreteModel:
    """The model with A1 and B from θ (the validation figures stay those of the CLOE model)."""
    a = np.convolve(np.concatenate([[1.0], theta[:n_a]]), [1.0, -1.0])
    extra = dict(model.extra) | {"output_error_iterations": float(iterations)}
    return DiscreteModel(
        a=as_tuple(a), b=tuple(float(x) for x in theta[n_a:]), delay=model.delay,
        ts=model.ts, method=model.method, r0=model.r0, rn_max=model.rn_max,
        n_samples=model.n_samples, alpha=model.alpha,
        passed_validation=model.passed_validation, integrator=True, passes=model.passes,
        extra=extra)


__all__ = [
    "CandidateResult",
    "DelaySelection",
    "EstimationOptions",
    "IdentificationError",
    "IdentificationResult",
    "candidate_model",
    "choose_delay",
    "identify_axis",
    "model_uncertainty",
    "rank_candidates",
    "run_candidate",
    "select_delay",
    "select_refined",
]
