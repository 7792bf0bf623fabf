"""Closed-loop identification (PRBS, CLOE family) of the machine axes.

Pure numerical core (numpy/scipy, no ROS) of thesis Appendix A (Xi Xuecheng, "Improving
contouring accuracy in CNC machines", NUS 2008) after Landau & Karimi (Automatica 1997):

* :mod:`.prbs` -- maximum-length PRBS excitation;
* :mod:`.preprocess` -- integrator removal, scaling, equivalent controller (A.4);
* :mod:`.paa` -- parameter adaptation algorithm and gain profiles (A-8 ... A-11);
* :mod:`.cloe` -- CLOE, F-CLOE, AF-CLOE, X-CLOE and the LS (ARX) reference (A.3);
* :mod:`.validation` -- closed-loop uncorrelation test, R(0), R_N(i) (A.5);
* :mod:`.cloe_kernel` -- the compiled (numba) per-sample loop of the CLOE family;
* :mod:`.output_error` -- the direct output-error model: Cramér-Rao bound, ML refinement;
* :mod:`.uncertainty` -- covariance, ± 3σ and the frequency-response band of a model;
* :mod:`.planner` -- the shortest experiment that reaches a requested accuracy;
* :mod:`.robustness` -- whether a model's band keeps the model-based laws stable;
* :mod:`.session` -- the identification run as a pure state machine (the node's logic);
* :mod:`.identify` -- method ranking, delay search, :func:`identify_axis` (A.6);
* :mod:`.model` -- :class:`DiscreteModel`, :class:`RSTController`;
* :mod:`.experiment` -- closed-loop simulation and experiment safety checks;
* :mod:`.errors` -- domain errors (all :class:`ValueError`).

Example (the thesis experiment: P loop Kp = 1 V/mm, PRBS on the reference)::

    from cnc_identification import identify_axis, prbs

    r = prbs(9, divider=2, amplitude=0.1, length=4000)      # reference [mm]
    # ... run the loop u = r - y on the machine, record u [V] and y [mm] ...
    result = identify_axis(u, y, ts=1e-3, reference=r)       # delays 1..4, 4 methods
    model = result.model                                     # y/u = q^-d B/A [mm/V]
    print(result.table())                                    # Table A.1 statistics
    params = model.to_dict()                                 # for a YAML parameter file
"""

from .cloe import (
    ALL_METHODS,
    Estimate,
    GainReset,
    Method,
    afcloe,
    cloe,
    estimate,
    fcloe,
    least_squares_arx,
    xcloe,
)
from .errors import (
    ConfigurationError,
    ControllerMismatchError,
    DataShapeError,
    DataTooShortError,
    IdentificationError,
    InsufficientExcitationError,
    NonFiniteDataError,
    PlantNotMovingError,
    PredictorDivergedError,
    UnstableEstimateError,
)
from .experiment import (
    AbortReason,
    ClosedLoopRecord,
    SafetyLimits,
    SafetyViolation,
    check_plan,
    check_record,
    check_sample,
    simulate_closed_loop_experiment,
)
from .identify import (
    CandidateResult,
    DelaySelection,
    EstimationOptions,
    IdentificationResult,
    identify_axis,
    rank_candidates,
    select_delay,
)
from .model import DiscreteModel, RSTController
from .paa import AdaptationGain, GainProfile
from .prbs import TAPS, prbs, prbs_bits, prbs_period
from .preprocess import IdentificationData, infer_resolution, postprocess, preprocess
from .validation import ValidationResult, closed_loop_prediction, cross_correlation_test, validate

__all__ = [
    "ALL_METHODS",
    "TAPS",
    "AbortReason",
    "AdaptationGain",
    "CandidateResult",
    "ClosedLoopRecord",
    "ConfigurationError",
    "ControllerMismatchError",
    "DataShapeError",
    "DataTooShortError",
    "DelaySelection",
    "DiscreteModel",
    "Estimate",
    "EstimationOptions",
    "GainProfile",
    "GainReset",
    "IdentificationData",
    "IdentificationError",
    "IdentificationResult",
    "InsufficientExcitationError",
    "Method",
    "NonFiniteDataError",
    "PlantNotMovingError",
    "PredictorDivergedError",
    "RSTController",
    "SafetyLimits",
    "SafetyViolation",
    "UnstableEstimateError",
    "ValidationResult",
    "afcloe",
    "check_plan",
    "check_record",
    "check_sample",
    "cloe",
    "closed_loop_prediction",
    "cross_correlation_test",
    "estimate",
    "fcloe",
    "identify_axis",
    "infer_resolution",
    "least_squares_arx",
    "postprocess",
    "prbs",
    "prbs_bits",
    "prbs_period",
    "preprocess",
    "rank_candidates",
    "select_delay",
    "simulate_closed_loop_experiment",
    "validate",
    "xcloe",
]
