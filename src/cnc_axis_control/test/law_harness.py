"""Shared set-up of the control-law tests: Table A.2 models, machines, contexts, references.

Not a test module (no ``test_`` prefix); the law tests import it from their own directory.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from cnc_axis_control.closed_loop import ClosedLoopRun, Switch, simulate
from cnc_axis_control.gains import matched_gains
from cnc_axis_control.laws.base import AxisController, LawContext
from cnc_axis_control.laws.parameters import LawSettings
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import build_law
from cnc_axis_control.typed_settings import replace_values
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_interpolator.trajectory import SampledTrajectory, sample_program, steady_state_mask
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_fit import default_axis_params

if TYPE_CHECKING:
    from collections.abc import Mapping

    from cnc_common.machine import SampledMachine
    from cnc_interpolator.geometry import Program
    from cnc_sim_plant.dynamics import AxisDynamics

TS = TABLE_A2_TS
PREVIEW = 20  # samples: the axis node's default preview
MODELS = {a: AxisModel.from_lists(v["b"], v["a"], TABLE_A2_DELAY, TS) for a, v in TABLE_A2.items()}
KP = matched_gains(MODELS)  # K = Kp Kv = 100 1/s on both axes
LINEAR = MeasurementChain(saturation=math.inf, quantization=0.0)
ENCODER = MeasurementChain(saturation=10.0, quantization=0.001)  # 1 BLU = 1 um, +-10 V DAC


def context(axis: str, *, realtime: bool = False, **params: object) -> LawContext:
    """Return the law context of ``axis``: default settings, matched Kp, Table A.2 model.

    ``params`` override settings by parameter name (``**{"tseec.gain": 0.5}``); ``realtime``
    is the axis node's ``mode: realtime``.
    """
    settings = replace_values(LawSettings(), {"kp": KP[axis], **params})
    return LawContext(axis, TS, settings, MODELS[axis], PREVIEW, realtime=realtime)


def laws(name: str, per_axis: Mapping[str, Mapping[str, object]] | None = None, *,
         realtime: bool = False, **params: object) -> dict[str, AxisController]:
    """Return law ``name`` for both axes (``per_axis`` overrides per axis)."""
    extra = per_axis or {}
    return {a: build_law(name, context(a, realtime=realtime, **{**params, **extra.get(a, {})}))
            for a in MODELS}


def linear_machine(gain: Mapping[str, float] | None = None) -> Machine:
    """Return the Table A.2 machine (no quantization, no noise, no saturation)."""
    scale = gain or {}
    axes = {a: DiscreteAxis([c * scale.get(a, 1.0) for c in v["b"]], v["a"], TABLE_A2_DELAY)
            for a, v in TABLE_A2.items()}
    return Machine(axes, chains=dict.fromkeys(TABLE_A2, LINEAR), ts=TS)


def delayed_linear_machine(extra: int) -> Machine:
    """Return the Table A.2 machine with ``extra`` samples more delay than the laws' model."""
    axes = {a: DiscreteAxis(v["b"], v["a"], TABLE_A2_DELAY + extra) for a, v in TABLE_A2.items()}
    return Machine(axes, chains=dict.fromkeys(TABLE_A2, LINEAR), ts=TS)


class LateMachine:
    """A machine whose axes get some commands one period late, as a real-time plant does.

    In real time the plant applies each axis's newest command at every tick
    (:meth:`cnc_sim_plant.lockstep.CommandGate.take_latest`): when u(k) of an axis is late,
    u(k-1) is applied again at sample k (and u(k) is superseded by u(k+1) if that one is in
    time). Each axis's command is late with probability ``late`` per sample, drawn from a
    seeded generator; ``late = 1`` is exactly one sample more delay.
    """

    def __init__(self, inner: Machine, *, late: float, seed: int = 7) -> None:
        self.inner = inner
        self.axis_names = inner.axis_names
        self.ts = inner.ts
        self.late = late
        self._rng = np.random.default_rng(seed)
        self._previous = [0.0] * len(inner.axis_names)

    def measure(self) -> tuple[list[float], list[float]]:
        return self.inner.measure()

    def advance(self, commands: list[float]) -> list[float]:
        late = self._rng.random(len(commands)) < self.late
        applied = [old if is_late else new
                   for old, new, is_late in zip(self._previous, commands, late, strict=True)]
        self._previous = list(commands)
        return self.inner.advance(applied)


class RecordingMachine(Machine):
    """A machine that also records the true positions at every measurement."""

    def __init__(self, models: Mapping[str, AxisDynamics], chain: MeasurementChain) -> None:
        super().__init__(models, chains=dict.fromkeys(models, chain), ts=TS)
        self.true: list[list[float]] = []

    def measure(self) -> tuple[list[float], list[float]]:
        self.true.append(self.true_positions())
        return super().measure()


def physical_machine(*, gain: Mapping[str, float] | None = None, friction: bool = True,
                     friction_scale: float = 1.0) -> RecordingMachine:
    """Return the physical drive model of both axes (config defaults) with a 1 um encoder."""
    axes = {}
    for a in MODELS:
        params = default_axis_params(a)
        fr = params.friction
        if fr is not None and friction_scale != 1.0:
            fr = dataclasses.replace(fr, coulomb=fr.coulomb * friction_scale,
                                     static=fr.static * friction_scale)
        params = dataclasses.replace(
            params, velocity_gain=params.velocity_gain * (gain or {}).get(a, 1.0),
            friction=fr if friction else None)
        axes[a] = PhysicalAxis(params, sample_time=TS)
    return RecordingMachine(axes, ENCODER)


def reference_of(traj: SampledTrajectory) -> np.ndarray:
    """Return the (3, N, 2) reference of a sampled trajectory."""
    return np.stack([traj.position, traj.velocity, traj.acceleration])


def run(lawset: Mapping[str, AxisController], machine: SampledMachine, program: Program, *,
        switches: tuple[Switch, ...] = ()) -> tuple[ClosedLoopRun, SampledTrajectory]:
    """Run ``program`` through the closed loop; returns the run and the trajectory."""
    traj = sample_program(program, dt=TS)
    return simulate(lawset, machine, reference_of(traj), preview=PREVIEW,
                    switches=switches), traj


def steady(traj: SampledTrajectory, *, settle: float = 0.15, margin: float = 0.03
           ) -> np.ndarray:
    """Steady-state samples: cruise, >= ``settle`` s after it starts, >= ``margin`` before it ends.

    The margin excludes the last samples of a cruise phase, in which laws with a preview
    (ZPETC, TSEEC's zero-phase filter) already act on the coming deceleration.
    """
    mask = steady_state_mask(traj, settle_time=settle)
    cruise = np.asarray(traj.cruise, dtype=bool)
    ends = np.nonzero(cruise & ~np.roll(cruise, -1))[0]
    for end in ends:
        mask[max(end - round(margin / TS) + 1, 0) : end + 1] = False
    return mask


def reversals(traj: SampledTrajectory) -> list[int]:
    """Samples at which an axis's reference velocity changes sign."""
    out: list[int] = []
    for i in range(traj.velocity.shape[1]):
        v = traj.velocity[:, i]
        out += np.nonzero(np.sign(v[1:]) * np.sign(v[:-1]) < 0)[0].tolist()
    return sorted(out)


def radial_um(points: np.ndarray, centre: tuple[float, float], radius: float) -> np.ndarray:
    """Signed radial error |p - c| - R of points (N, 2) in um."""
    p = np.asarray(points)
    return np.asarray((np.hypot(p[:, 0] - centre[0], p[:, 1] - centre[1]) - radius) * 1e3)
