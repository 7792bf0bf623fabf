"""Switching control laws live, mid-contour, through the parameter service.

The run is a lockstep 10 mm-radius circle at 1000 mm/min on the linear Table A.2 plant; the
test switches both axes through every registered law while it runs and records every command
of axis x. References: the steady-state sample-to-sample change of each law's command on the
same circle, from the ROS-free loop (closed_loop.simulate, the graph's exact computation).
Every sample from a switch to the next one is checked against the new law's reference.
"""

from __future__ import annotations

import functools
import re
import subprocess
import time

import numpy as np
import pytest
import rclpy
from graph_helpers import ROOT, start_job
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.gains import matched_gains
from cnc_axis_control.laws.base import LawContext
from cnc_axis_control.laws.feedforward import closed_loop_magnitude
from cnc_axis_control.laws.handover import path_shift_allowance
from cnc_axis_control.laws.parameters import HandoverSettings, LawSettings
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import build_law, law_names
from cnc_axis_control.settings import AxisSettings
from cnc_axis_control.typed_settings import replace_values
from cnc_common.table_a2 import TABLE_A2
from cnc_interpolator.program_format import program_to_dict
from cnc_interpolator.standard_parts import circle_program
from cnc_interpolator.trajectory import sample_program, steady_state_mask
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain
from cnc_tools.params.tool import set_parameters

pytestmark = pytest.mark.timing

PROGRAM = circle_program(10.0, 1000.0)
LINEAR = {"quantization": 0.0, "saturation": 1000.0}
MODELS = {a: AxisModel.from_lists(v["b"], v["a"], 3, 1e-3) for a, v in TABLE_A2.items()}
KP = matched_gains(MODELS)
PREVIEW = AxisSettings().preview  # samples of reference the axis node looks ahead
ORDER = [n for n in law_names() if n != "p"] + ["p"]
# The handover bounds each change by the axis's steady command change T R w^2 / Kv; P's own
# steady change is smaller by its radial attenuation |Gcl(j w)| (1/|Gcl| - 1 = 3.8e-5 on X at
# w = 1.67 rad/s, 0.04 uV of 1.09 mV per sample); the other laws' own changes equal the bound.
TOLERANCE = 1.0 / closed_loop_magnitude(MODELS["x"], KP["x"], 1000.0 / 60.0 / 10.0) - 1.0 + 1e-9


def shift_rate(previous: str, law: str) -> float:
    """The handover's path shift's share of the command change from ``previous`` to ``law``."""
    lags = [build_law(name, LawContext("x", 1e-3, replace_values(LawSettings(), {"kp": KP["x"]}),
                                       MODELS["x"], 20)).steady_lag for name in (previous, law)]
    return path_shift_allowance(lags[1] - lags[0], HandoverSettings().blend_time)


@functools.cache
def _steady_step(law: str) -> float:
    """Largest steady-state |u(k) - u(k-1)| of ``law`` on axis x, without switching."""
    settings = {a: replace_values(LawSettings(), {"kp": KP[a]}) for a in MODELS}
    laws = {a: build_law(law, LawContext(a, 1e-3, settings[a], MODELS[a], 20))
            for a in MODELS}
    chain = MeasurementChain(saturation=1000.0, quantization=0.0)
    machine = Machine({a: DiscreteAxis(v["b"], v["a"], 3) for a, v in TABLE_A2.items()},
                      chains=dict.fromkeys(TABLE_A2, chain), ts=1e-3)
    traj = sample_program(PROGRAM, dt=1e-3)
    run = simulate(laws, machine, np.stack([traj.position, traj.velocity, traj.acceleration]))
    steady = steady_state_mask(traj, settle_time=0.2)
    return float(np.abs(np.diff(run.command[:, 0]))[steady[1:]].max())


def test_switching_laws_mid_contour_is_bumpless(tmp_path, ros_context) -> None:
    node = Node("test_switcher", context=ros_context)
    commands: dict[int, float] = {}

    def on_command(msg: JointState) -> None:
        k = msg.header.stamp.sec * 1000 + msg.header.stamp.nanosec // 1_000_000
        assert k not in commands or commands[k] == msg.effort[0]  # a resend repeats itself
        commands[k] = msg.effort[0]

    # Subscribe before the graph starts: the plant does not wait for this subscriber, and a
    # late match would lose the first commands (the topic is not latched).
    node.create_subscription(JointState, "/cnc/x/command", on_command, 10000)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    run_dir = tmp_path / "run"
    process = start_job({"name": "switching", "program": program_to_dict(PROGRAM),
                         "machine": LINEAR, "execution": "isolated"}, run_dir)

    def spin_until(count: int, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while len(commands) < count and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        assert len(commands) >= count, f"only {len(commands)} commands after {timeout} s"

    spin_until(400)
    for law in ORDER:
        for axis in ("x", "y"):
            [(_, ok, reason)] = set_parameters(node, f"/axis_{axis}", [("controller", law)],
                                               timeout=30.0)
            assert ok, reason
        spin_until(len(commands) + 250)
    # Rejections leave the running law untouched, each with its reason.
    [(_, ok, reason)] = set_parameters(node, "/axis_x", [("controller", "pid")])
    assert not ok
    assert "'pid' is not one of" in reason
    [(_, ok, reason)] = set_parameters(node, "/axis_x", [("kp", 50.0)])
    assert not ok
    assert "outside the stable range" in reason

    while process.poll() is None:
        executor.spin_once(timeout_sec=0.02)
    output = process.stdout.read() if process.stdout else ""
    assert process.returncode == 0, output
    node.destroy_node()

    n = sample_program(PROGRAM, dt=1e-3).n_samples
    assert sorted(commands) == list(range(n)), "a sample is missing or doubled"
    switches = [(m.group(1), int(m.group(2)))
                for m in re.finditer(r"axis x: now (\w+) from sample (\d+)", output)]
    assert [law for law, _ in switches] == ORDER
    u = np.array([commands[k] for k in range(n)])
    steady = steady_state_mask(sample_program(PROGRAM, dt=1e-3), settle_time=0.2)
    # The handover's rate bound looks PREVIEW samples ahead (HandoverPlan.bound, eq. 6): once
    # the preview reaches the circle's end ramp, a handover still running may change as fast as
    # that ramp will ask, more than the steady change. The check ends there.
    last = int(np.nonzero(steady)[0].max()) + 1 - PREVIEW
    assert switches[-1][1] < last - 100, f"switched too late ({switches[-1][1]}) to check"
    ends = [k for _, k in switches[1:]] + [last]
    for previous, (law, k), end in zip(["p", *ORDER[:-1]], switches, ends, strict=True):
        # The first command of the new law continues the last one, and no sample of the
        # handover, from the switch to the next one (or to the end of the steady part that the
        # preview sees), changes by more than the new law's own steady change.
        assert u[k] == u[k - 1], (law, k)
        steps = np.abs(np.diff(u[k - 1 : end]))
        worst = int(steps.argmax())
        assert steps[worst] <= _steady_step(law) * (1 + TOLERANCE + shift_rate(previous, law)), (
            law, k, worst, steps[worst], _steady_step(law))


def test_model_based_law_without_model_is_refused(ros_context) -> None:
    exe = ROOT / "install" / "cnc_axis_control" / "lib" / "cnc_axis_control" / "axis_controller"
    process = subprocess.Popen([str(exe), "--ros-args", "-r", "__node:=axis_bare",
                                "-p", "axis:=x"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    node = Node("test_bare", context=ros_context)
    try:
        needs_model = [n for n in law_names() if n in ("tseec", "zpetc", "ismc")]
        if not needs_model:
            pytest.skip("no model-based law is registered")
        for law in needs_model:
            [(_, ok, reason)] = set_parameters(node, "/axis_bare", [("controller", law)],
                                               timeout=30.0)
            assert not ok
            assert "needs an axis model" in reason
    finally:
        node.destroy_node()
        process.terminate()
        process.wait(timeout=10)
