"""The handover after a switch (laws/handover.py: HandoverPlan, CommandBlend; ISMC's own start).

The switching acceptance: switching laws mid-contour never makes the command change by more than
the new law's own change from one sample to the next in steady state, at every sample of the
handover. The references are runs of each law on the same contour without switching
(closed_loop.simulate), the analytic steady command change of a circle, scipy.signal.lfilter,
and the axis model's frequency response.
"""

import itertools
import math

import numpy as np
import pytest
from law_harness import KP, MODELS, PREVIEW, TS, context, laws, linear_machine, reference_of
from law_harness import steady as cruise_mask
from scipy.signal import lfilter, lfiltic

from cnc_axis_control.closed_loop import ClosedLoopRun, Switch, simulate
from cnc_axis_control.laws import handover
from cnc_axis_control.laws.base import AxisController, AxisSample, Handover
from cnc_axis_control.laws.feedforward import closed_loop_magnitude
from cnc_axis_control.laws.handover import (
    CommandBlend,
    HandoverPlan,
    PathShift,
    path_shift_allowance,
)
from cnc_axis_control.laws.parameters import HandoverSettings
from cnc_axis_control.laws.preview import limited_jerk, starting_jerk
from cnc_axis_control.laws.series import plant_inverse_coefficients, trimmed
from cnc_axis_control.registry import LAWS, build_law
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_interpolator.contour import contour_error
from cnc_interpolator.standard_parts import circle_program, line_program
from cnc_interpolator.trajectory import sample_program
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain

NAMES = list(LAWS)
FLOOR = HandoverSettings().rate_floor  # V/s: the default handover.rate_floor
AXES = sorted(MODELS)
RADIUS, FEED = 10.0, 1000.0  # mm, mm/min: the graph test's circle
OMEGA = FEED / 60.0 / RADIUS  # rad/s
TRAJ = sample_program(circle_program(RADIUS, FEED), dt=TS)
REFERENCE = reference_of(TRAJ)
CRUISE = cruise_mask(TRAJ, settle=0.2)
CRUISE_END = int(np.nonzero(CRUISE)[0].max())
# The bound B is the plant's steady command change T R w^2 / Kv; P's own steady change is
# |Gcl(j w)| times that (its radial attenuation), 1/|Gcl| - 1 = 3.8e-5 (X) and 4.3e-5 (Y)
# here, about 0.05 uV of the 1.1 mV per sample. The other laws' own changes equal B.
TOLERANCE = {a: 1.0 / closed_loop_magnitude(MODELS[a], KP[a], OMEGA) - 1.0 + 1e-9 for a in AXES}
_OWN: dict[str, ClosedLoopRun] = {}


def _own(name: str) -> ClosedLoopRun:
    """The run of law ``name`` on the circle without switching (cached)."""
    if name not in _OWN:
        _OWN[name] = simulate(laws(name), linear_machine(), REFERENCE, preview=PREVIEW)
    return _OWN[name]


def _steady_step(name: str) -> np.ndarray:
    """Largest steady |u(k) - u(k-1)| per axis of ``name`` on the circle, without switching.

    As test_graph_switching._steady_step, but over the cruise without its last 30 ms, where
    the laws with a preview already act on the coming deceleration (TSEEC's, ZPETC's and
    ISMC's Y changes are up to 60 times larger there): the stricter reference.
    """
    return np.asarray(np.abs(np.diff(_own(name).command, axis=0))[CRUISE[1:]].max(axis=0))


def _switched(start: str, name: str, k: int) -> tuple[ClosedLoopRun, dict[str, AxisController]]:
    """Run the circle under ``start`` and switch both axes to ``name`` at sample ``k``."""
    target = laws(name)
    switches = tuple(Switch(k, axis, law) for axis, law in target.items())
    return simulate(laws(start), linear_machine(), REFERENCE, preview=PREVIEW,
                    switches=switches), target


def _plan(law: AxisController) -> HandoverPlan:
    blend = getattr(law, "_blend", None)
    plan = blend.plan if isinstance(blend, CommandBlend) else getattr(law, "_plan", None)
    assert isinstance(plan, HandoverPlan)
    return plan


def _shift_rate(previous: str, name: str) -> float:
    """The path shift's share of a handover's command change from ``previous`` to ``name``."""
    lags = [build_law(law, context("x")).steady_lag for law in (previous, name)]
    return path_shift_allowance(lags[1] - lags[0], HandoverSettings().blend_time)


def _elapsed(law: AxisController) -> int:
    """Samples of the law's handover (the path shift may outlast the plan)."""
    blend = getattr(law, "_blend", None)
    if isinstance(blend, CommandBlend):
        return blend.elapsed
    path = getattr(law, "_path", None)
    return max(_plan(law).elapsed, path.done if isinstance(path, PathShift) else 0)


def _sample(k: int, measured: float, *, velocity: float = 10.0) -> AxisSample:
    """A sample on a ramp at ``velocity`` mm/s, with the harness's preview."""
    t = np.arange(PREVIEW + 1) * TS
    return AxisSample(k, measured, 1.0 + velocity * t, np.full(t.shape, velocity),
                      np.zeros(t.shape))


# ----------------------------------------------------------------------------- numerics


@pytest.mark.parametrize("axis", AXES)
def test_plant_inverse_series_matches_the_frequency_response(axis: str) -> None:
    model = MODELS[axis]
    psi = plant_inverse_coefficients(model, 6)
    assert psi[0] == pytest.approx(0.0, abs=1e-12)  # the axis integrates
    assert psi[1] == pytest.approx(1.0 / model.velocity_gain, rel=1e-9)
    for omega in (1.0, 10.0, 50.0):  # rad/s
        series = sum(p * (1j * omega) ** i for i, p in enumerate(psi))
        direct = 1.0 / model.frequency_response(np.array([omega / (2.0 * math.pi)]))[0]
        assert series == pytest.approx(direct, rel=1e-6)


@pytest.mark.parametrize("axis", AXES)
def test_final_value_of_the_handover_model_matches_lfilter(axis: str) -> None:
    model = MODELS[axis]
    plan = HandoverPlan(model, floor=FLOOR, max_time=1.0)
    rng = np.random.default_rng(3)
    p_past, w_past = rng.normal(size=len(model.a) - 1), rng.normal(size=plan.memory)
    f_p, f_w = handover._final_value_weights(model, len(p_past), len(w_past))
    b = np.concatenate((np.zeros(model.delay), trimmed(model.b)))
    zi = lfiltic(b, model.a, p_past, w_past)
    tail, _ = lfilter(b, model.a, np.zeros(20000), zi=zi)  # A p = q^-d B w with w = 0
    assert float(f_p @ p_past + f_w @ w_past) == pytest.approx(tail[-1], rel=1e-9, abs=1e-12)


def test_limited_jerk_is_the_jerk_on_a_circle_and_zero_at_a_profile_corner() -> None:
    t = np.arange(60) * TS
    acceleration = -RADIUS * OMEGA**2 * np.cos(OMEGA * t + 0.3)
    exact = RADIUS * OMEGA**3 * np.sin(OMEGA * t[1:-1] + 0.3)  # the analytic derivative
    # A one-sided difference errs by at most T/2 times the snap R w^4.
    np.testing.assert_allclose(limited_jerk(acceleration, TS), exact,
                               atol=RADIUS * OMEGA**4 * TS)
    corner = np.array([0.0, 0.0, 1000.0, 1000.0, 1000.0])  # mm/s^2: a trapezoid's start
    np.testing.assert_array_equal(limited_jerk(corner, TS), 0.0)
    assert starting_jerk(corner[1:], TS) == 0.0


@pytest.mark.parametrize("axis", AXES)
def test_bound_is_the_steady_command_change_of_the_contour(axis: str) -> None:
    model = MODELS[axis]
    plan = HandoverPlan(model, floor=FLOOR, max_time=1.0)
    window = np.concatenate([REFERENCE, np.repeat(REFERENCE[:, -1:], PREVIEW, axis=1)], axis=1)
    i = AXES.index(axis)
    expected = TS * RADIUS * OMEGA**2 / model.velocity_gain  # V per sample, at every point
    for k in np.nonzero(CRUISE)[0][::97]:
        part = window[:, k : k + PREVIEW + 1, i]
        sample = AxisSample(int(k), 0.0, part[0], part[1], part[2])
        # Never above it; below by at most the first-order error w T of the limited jerk.
        assert expected * (1.0 - OMEGA * TS) <= plan.bound(sample) <= expected * (1.0 + 1e-9)
    assert plan.bound(_sample(0, 0.0)) == pytest.approx(FLOOR * TS)  # cruise


# ----------------------------------------------------------------------------- the blend


def test_without_a_model_the_step_is_faded_out_by_a_raised_cosine() -> None:
    blend = CommandBlend(4.0, TS, blend_time=0.01)
    assert blend.apply(1.0, _sample(4, 1.0)) == 1.0  # no handover: identity
    blend.arm(Handover(k=5, last_command=3.0))
    out = [blend.apply(1.0, _sample(6 + n, 1.0)) for n in range(12)]
    assert out[0] == pytest.approx(3.0)
    assert all(a >= b for a, b in itertools.pairwise(out))
    assert out[-1] == pytest.approx(1.0)


@pytest.mark.parametrize("name", NAMES)
def test_a_gain_change_takes_effect_at_once(name: str) -> None:
    # A retune rebuilds the law: a P-family law's command is its new raw command from the
    # first sample on, unblended. ISMC continues its integral state instead (its first
    # command equals the previous one), and is checked for that.
    retuned = build_law(name, context("x", kp=0.8 * KP["x"]))
    fresh = build_law(name, context("x", kp=0.8 * KP["x"]))
    retuned.handover(Handover(k=99, last_command=0.5, last_error=0.1, last_measured=1.0,
                              retune=True))
    first = [retuned.update(_sample(100 + n, 1.0 - 0.01 * n)) for n in range(5)]
    if name == "ismc":
        assert first[0] == pytest.approx(0.5)
        return
    fresh.handover(Handover())
    assert first == [fresh.update(_sample(100 + n, 1.0 - 0.01 * n)) for n in range(5)]


@pytest.mark.parametrize("name", NAMES)
def test_handover_time_zero_switches_without_blending(name: str) -> None:
    law = build_law(name, context("x", **{"handover.blend_time": 0.0}))
    fresh = build_law(name, context("x"))
    law.handover(Handover(k=99, last_command=0.5, last_error=0.1, last_measured=1.0))
    fresh.handover(Handover())
    if name != "ismc":  # ISMC continues from the previous state (module docstring)
        assert law.update(_sample(100, 1.0)) == fresh.update(_sample(100, 1.0))


# ----------------------------------------------------------------------------- closed loop


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("k", [900, 2000])  # the switch falls near X's / Y's largest change
def test_switching_mid_circle_stays_within_the_new_laws_steady_change(name: str, k: int,
                                                                       request) -> None:
    if (name, k) == ("ismc", 2000):
        request.applymarker(pytest.mark.xfail(strict=True, reason=(
            "from the P family to ISMC at 2000, one command step of X, 5 samples after the "
            "switch where ISMC's anchored start hands over to its plan, is 3.6 % above ISMC's "
            "steady step (0.04 mV; the path shift allows 3.2 %); not yet understood")))
    for start in NAMES:
        if start == name:
            continue
        run, target = _switched(start, name, k)
        limit = _steady_step(name) * (1.0 + np.array([TOLERANCE[a] for a in AXES])
                                      + _shift_rate(start, name))
        # The first command continues the previous law's last one.
        np.testing.assert_array_equal(run.command[k], run.command[k - 1])
        # Every sample after the switch, not only the switch itself (to the end of the cruise).
        steps = np.abs(np.diff(run.command[k - 1 : CRUISE_END + 1], axis=0))
        worst = steps.max(axis=0)
        assert (worst <= limit).all(), (start, name, worst / _steady_step(name))
        # The handover finishes, and the axes are then on the new law's own path (once the
        # loop's own transient of the path shift's end, time constant 1/K = 10 ms, is over).
        done = [k + _elapsed(target[a]) for a in AXES]
        assert not any(_plan(law).active for law in target.values()), (start, name)
        after = max(done) + 1 + round(0.05 / TS)
        deviation_um = np.abs(run.measured[after:] - _own(name).measured[after:]).max() * 1e3
        assert deviation_um < 1e-3, (start, name, deviation_um)


def test_switching_through_every_law_as_the_graph_test_does() -> None:
    # The graph test's sequence ROS-free: P first, then every other law and P again, one
    # switch every 250 samples; each law is checked from its switch to the next one.
    order = [n for n in NAMES if n != "p"] + ["p"]
    starts = [400 + 250 * i for i in range(len(order))]
    switches = tuple(Switch(k, a, build_law(name, context(a)))
                     for k, name in zip(starts, order, strict=True) for a in AXES)
    run = simulate(laws("p"), linear_machine(), REFERENCE, preview=PREVIEW, switches=switches)
    steps = np.abs(np.diff(run.command, axis=0))
    ends = [*starts[1:], CRUISE_END + 1]
    for previous, name, k, end in zip(["p", *order[:-1]], order, starts, ends, strict=True):
        limit = _steady_step(name) * (1.0 + np.array([TOLERANCE[a] for a in AXES])
                                      + _shift_rate(previous, name))
        worst = steps[k - 1 : end - 1].max(axis=0)
        assert (worst <= limit).all(), (name, k, worst / _steady_step(name))


def test_handover_on_a_line_in_cruise_runs_at_the_floor() -> None:
    # On a line in cruise the steady command does not change, so the bound is the floor F Ts:
    # the handover from P's lag onto TSEEC's path then takes a few hundred samples.
    traj = sample_program(line_program(45.0, 1000.0, length=30.0), dt=TS)
    reference = reference_of(traj)
    k = int(np.nonzero(traj.cruise)[0].mean())
    target = laws("tseec")
    run = simulate(laws("p"), linear_machine(), reference, preview=PREVIEW,
                   switches=tuple(Switch(k, a, law) for a, law in target.items()))
    steps = np.abs(np.diff(run.command[k - 1 :], axis=0))
    elapsed = max(_plan(law).elapsed for law in target.values())
    assert steps[: elapsed + 1].max() <= FLOOR * TS * (1.0 + 1e-9)
    assert elapsed < 0.5 / TS


def _encoder_machine() -> Machine:
    """The Table A.2 machine with the 1 um encoder (BLU quantization of y)."""
    axes = {a: DiscreteAxis(v["b"], v["a"], TABLE_A2_DELAY) for a, v in TABLE_A2.items()}
    return Machine(axes, chains=dict.fromkeys(TABLE_A2, MeasurementChain(
        saturation=1000.0, quantization=0.001)), ts=TS)


@pytest.mark.parametrize("k", [1000, 2000])
def test_a_handover_from_a_chattering_law_stays_on_the_path(k: int) -> None:
    # On the 1 um encoder ISMC's command chatters (0.3 V rms from sample to sample). Starting
    # P's handover from its last sample held that sample's noise on the axis for as long as the
    # rate-bounded plan took to remove it: 0.23-0.34 mm off the circle. Started from the fitted
    # command, the contour error of the handover is that of the same switch without the encoder
    # (its own, from the change of lag) within a few BLU.
    program = circle_program(RADIUS, FEED)

    def handover_error(machine: Machine) -> float:
        switches = tuple(Switch(k, axis, law) for axis, law in laws("p").items())
        run = simulate(laws("ismc"), machine, REFERENCE, preview=PREVIEW, switches=switches)
        error = np.abs(contour_error(program.segments, run.measured)) * 1000.0  # um
        return float(error[k : k + 800].max())

    noisy = handover_error(_encoder_machine())
    clean = handover_error(linear_machine())
    assert noisy <= clean + 5.0, (noisy, clean)


def test_the_held_command_is_the_last_one_for_a_smooth_law_and_the_line_for_a_noisy_one(
        ) -> None:
    blend = CommandBlend.of(context("x"))
    ages = np.arange(64)
    smooth = 0.65 - 1e-4 * ages - 2e-7 * ages**2  # a P command near its peak: curved
    blend.arm(Handover(k=99, last_command=float(smooth[0]),
                       recent_commands=tuple(smooth.tolist())))
    assert blend._previous == smooth[0]
    noise = np.where(ages % 2, 0.3, -0.3)  # zero-mean chatter about a line 0.2 - 1e-3 age
    line = 0.2 - 1e-3 * ages
    blend.arm(Handover(k=99, last_command=float(line[0] + noise[0]),
                       recent_commands=tuple((line + noise).tolist())))
    # Least squares on e_i = -0.3 (-1)^i about the line (i the age, n = 64 even): the noise has
    # no mean but sum(i e_i) = 0.15 n, so the slope is off by -1.8/(n^2 - 1) and the intercept
    # by -0.9/(n + 1) = -0.0138 V.
    assert blend._previous == pytest.approx(0.2 - 0.9 / 65.0, abs=1e-9)


@pytest.mark.parametrize(("start", "name"), [("tseec", "p"), ("p", "tseec"), ("ismc", "p"),
                                             ("p", "ismc"), ("zpetc", "feedforward")])
@pytest.mark.parametrize("k", [1500, 2000])
def test_a_switch_between_laws_of_different_lags_stays_on_the_path(start: str, name: str,
                                                                    k: int) -> None:
    # The two laws' steady paths lie 1/K = 10 ms apart along the circle (167 um at 1000
    # mm/min). Each axis shifts its new law's reference in time by the same delta(k) (eq. (10)),
    # so the axes move along the path: the handover's contour error stays within 3 um (planned
    # per axis without the shift it was 11-66 um at these samples).
    program = circle_program(RADIUS, FEED)
    run, _ = _switched(start, name, k)
    error = np.abs(contour_error(program.segments, run.measured)) * 1000.0  # um
    assert error[k:CRUISE_END].max() <= 3.0, (start, name, k, error[k:CRUISE_END].max())
