"""The driver backend: the plant's axes live on a LinuxCNC HAL machine (real drives or HAL's sim).

The plant node owns one HAL userspace component (name from the ``hal.component`` parameter,
default ``cnc_plant``) with these pins; a HAL file (``hal.nets_file``) wires them to the machine:

Per axis (``<comp>.<axis>.*``):

* ``command`` (float OUT, V): the analog velocity command u(k) to the drive;
* ``position-fb`` (float IN, mm): the encoder position y(k);
* ``velocity-fb`` (float IN, mm/s): drive or encoder velocity, used when
  ``hal.velocity_feedback`` is true (otherwise the backward difference of position-fb);
* ``enable`` (bit OUT): drive enable;
* ``enabled`` (bit IN): drive ready (amp-ready); the enable handshake waits for it, and a drop
  while running is a fault;
* ``fault`` (bit IN): drive fault; the plant stops;
* ``reference`` (float OUT, mm) and ``ferror-limit`` (float OUT, mm): r(k) of the newest sample
  and its following-error limit plus one sample's travel |v_r| Ts (while no reference is known:
  the measured position and ``min_ferror``), for a following-error trip in the servo thread;
* ``ferror-fault`` (bit IN): that trip's comparator, |r - y| > limit in the servo thread.

Per component (``<comp>.*``):

* ``heartbeat`` (bit OUT): toggles every sample. Wire it to HAL's ``watchdog`` so the drives stop
  if this process dies; that is the only protection against SIGKILL, since pins keep their last
  value;
* ``watchdog-enable`` (bit OUT): raised once the heartbeat runs. Wire it to
  ``watchdog.enable-in``: a rising edge re-arms a tripped watchdog;
* ``safety-fault`` (bit IN): the HAL side's latched safety chain has tripped (sim_machine.hal:
  ``estop_latch``, set by any axis's ``ferror-fault``, cleared by the rising edge of
  ``watchdog-enable``); it drops the drives in the thread itself, and the plant stops naming it;
* ``servo-count`` (u32 IN): the servo thread's count of its periods (HAL's ``threadtest``
  component's ``count``, its ``increment`` function added to the servo thread). With
  ``hal.servo_clock`` (the default) the plant takes a sample only when the count has advanced,
  its timer locked half a period behind the thread's edge: the thread is the sample clock, as
  in LinuxCNC, and the plant's wall-clock timer cannot drift against it.

Safety: :meth:`HalMachine.safe_stop` writes 0 V to every command and drops every enable and the
watchdog enable. The node calls it on any fault, on a command watchdog or deadline-miss limit,
and on exit; :meth:`HalMachine.advance` calls it itself before raising on a drive fault.

Commands written by the component are OUT pins and feedback IN pins: writing an IN pin would
silently overwrite its signal (ENVIRONMENT.md). The ``hal`` module comes from Debian's
linuxcnc-uspace for CPython 3.11 (``scripts/install_hal.sh`` makes it importable in the venv).
"""

from __future__ import annotations

import importlib
import math
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from cnc_common.errors import ConfigError
from cnc_sim_plant.errors import PlantError

if TYPE_CHECKING:
    from collections.abc import Callable

__all__ = [
    "HAL_INSTALL_HINT",
    "HalMachine",
    "HalSettings",
    "PinPort",
    "hal_unavailable_reason",
    "load_hal_file",
    "open_component",
]

HAL_INSTALL_HINT = (
    "install LinuxCNC HAL with `bash scripts/install_hal.sh` (Debian's linuxcnc-uspace; its hal "
    "module is built for CPython 3.11 and gets linked into the venv)"
)
HALCMD_TIMEOUT_S = 30.0  # a halcmd that waits on a wedged rtapi_app must not hang the node


class PinPort(Protocol):
    """Pins by name (without the component prefix): a ``hal.component`` or a test double."""

    def __getitem__(self, name: str) -> Any:
        """Return the value of pin ``name``."""
        ...

    def __setitem__(self, name: str, value: Any) -> None:
        """Write ``value`` to the OUT pin ``name``."""
        ...


@dataclass(frozen=True)
class HalSettings:
    """The ``hal.*`` parameters of the plant node (meanings and units in plant_specs)."""

    component: str = "cnc_plant"
    nets_file: str = ""
    enable_timeout: float = 1.0
    velocity_feedback: bool = False
    servo_clock: bool = True


def hal_unavailable_reason() -> str | None:
    """Return why the ``hal`` module cannot be imported, or None when it can."""
    try:
        importlib.import_module("hal")
    except ImportError as error:
        return f"the LinuxCNC HAL Python module is not importable ({error}): {HAL_INSTALL_HINT}"
    return None


def open_component(name: str, axes: tuple[str, ...]) -> Any:
    """Create the HAL component ``name`` with the pins of ``axes`` (module docstring); ready it.

    Raises:
        PlantError: HAL is not installed, or ``name`` already exists (a component left behind by
            a crash: ``halrun -U`` clears it, the launcher does so).
    """
    reason = hal_unavailable_reason()
    if reason is not None:
        raise PlantError(reason)
    hal = importlib.import_module("hal")
    try:
        component = hal.component(name)
    except hal.error as error:
        raise PlantError(
            f"cannot create HAL component {name!r} ({error}): a component of that name is left "
            "by a crashed plant (HAL prints 'duplicate component name'; `halrun -U` clears it, "
            "the launcher does so before every run), or HAL is not set up"
        ) from error
    for axis in axes:
        component.newpin(f"{axis}.command", hal.HAL_FLOAT, hal.HAL_OUT)
        component.newpin(f"{axis}.position-fb", hal.HAL_FLOAT, hal.HAL_IN)
        component.newpin(f"{axis}.velocity-fb", hal.HAL_FLOAT, hal.HAL_IN)
        component.newpin(f"{axis}.enable", hal.HAL_BIT, hal.HAL_OUT)
        component.newpin(f"{axis}.enabled", hal.HAL_BIT, hal.HAL_IN)
        component.newpin(f"{axis}.fault", hal.HAL_BIT, hal.HAL_IN)
        component.newpin(f"{axis}.reference", hal.HAL_FLOAT, hal.HAL_OUT)
        component.newpin(f"{axis}.ferror-limit", hal.HAL_FLOAT, hal.HAL_OUT)
        component.newpin(f"{axis}.ferror-fault", hal.HAL_BIT, hal.HAL_IN)
    component.newpin("safety-fault", hal.HAL_BIT, hal.HAL_IN)
    component.newpin("heartbeat", hal.HAL_BIT, hal.HAL_OUT)
    component.newpin("watchdog-enable", hal.HAL_BIT, hal.HAL_OUT)
    component.newpin("servo-count", hal.HAL_U32, hal.HAL_IN)
    component.ready()
    return component


def load_hal_file(path: str | Path, *, log: Path | None = None) -> None:
    """Run ``halcmd -f path`` and check its exit code (``halrun`` with stdin would exit 0).

    rtapi output goes to ``log`` (default: next to nothing, /dev/null): a pipe would hang until
    rtapi_app exits.

    Raises:
        ConfigError: the file is missing, halcmd is not installed, or a line of it failed.
    """
    file = Path(path)
    if not file.is_file():
        raise ConfigError(f"HAL file {str(file)!r} does not exist")
    target = log or Path("/dev/null")
    try:
        with target.open("ab") as sink:
            code = subprocess.call(["halcmd", "-f", str(file)], stdout=sink,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   timeout=HALCMD_TIMEOUT_S)
    except FileNotFoundError as error:
        raise ConfigError(f"halcmd not found ({error}): {HAL_INSTALL_HINT}") from error
    except subprocess.TimeoutExpired as error:
        raise ConfigError(f"halcmd -f {file} did not finish within {HALCMD_TIMEOUT_S} s"
                          ) from error
    if code != 0:
        detail = _tail(target) if log is not None else "run it by hand to see the failing line"
        raise ConfigError(f"halcmd -f {file} failed with exit code {code}: {detail}")


def _tail(log: Path, lines: int = 3) -> str:
    try:
        text = log.read_text(errors="replace").strip().splitlines()
    except OSError:
        return "(no log)"
    return " | ".join(text[-lines:])


class HalMachine:
    """The axes of a HAL machine behind the plant's :class:`~cnc_sim_plant.machine.MachineBackend`.

    Sample k: :meth:`measure` reads y(k) from the feedback pins (the velocity by backward
    difference unless the drive's velocity feedback is used); :meth:`advance` checks the drive
    faults, writes the saturated u(k), toggles the heartbeat and moves to k+1. Timing is the
    node's: it ticks on the wall clock.
    """

    def __init__(
        self,
        port: PinPort,
        axes: tuple[str, ...],
        ts: float,
        *,
        saturation: float,
        velocity_feedback: bool = False,
        enable_timeout: float = 1.0,
        servo_clock: bool = False,
        hold_limits: tuple[float, ...] | None = None,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        """Drive ``axes`` through ``port`` at sample time ``ts`` (s), |u| <= ``saturation`` V.

        ``enable_timeout`` (s) bounds the enable handshake; ``servo_clock``: samples follow the
        ``servo-count`` pin (module docstring); ``hold_limits``: each axis's following-error
        limit (mm) for the HAL side while no reference is known (its ``min_ferror``; default
        1 mm); ``on_close`` removes the component.
        """
        self.port = port
        self.axis_names = axes
        self.ts = ts
        self.k = 0
        self.saturation = saturation
        self.velocity_feedback = velocity_feedback
        self.enable_timeout = enable_timeout
        self.servo_clock = servo_clock
        self.hold_limits = hold_limits or (1.0,) * len(axes)
        self._on_close = on_close
        self._heartbeat = False
        self._measured_k = -1
        self._positions = [float(port[f"{a}.position-fb"]) for a in axes]
        self._velocities = [0.0] * len(axes)
        self.enabled = False
        self.closed = False

    # ------------------------------------------------------------------ lifecycle
    def beat(self) -> None:
        """Toggle the heartbeat pin (once per sample, and while waiting for the drives)."""
        self._heartbeat = not self._heartbeat
        self.port["heartbeat"] = self._heartbeat

    def enable(self, *, sleep: Callable[[float], None] = time.sleep,
               clock: Callable[[], float] = time.monotonic) -> None:
        """The enable handshake: no fault, heartbeat running, enable, wait for every drive ready.

        Raises:
            PlantError: a drive reports a fault, or is not ready within ``enable_timeout`` s
                (the machine is left safe: 0 V, enables dropped).
        """
        timeout = self.enable_timeout
        self._raise_on_fault("before enable")
        self.expect(None)  # the HAL side's trip holds the axes where they are
        self.beat()
        self.port["watchdog-enable"] = False
        sleep(self.ts)
        self.beat()
        self.port["watchdog-enable"] = True  # the rising edge arms (or re-arms) HAL's watchdog
        for axis in self.axis_names:
            self.port[f"{axis}.command"] = 0.0
            self.port[f"{axis}.enable"] = True
        deadline = clock() + timeout
        while True:
            waiting = [a for a in self.axis_names if not self.port[f"{a}.enabled"]]
            if not waiting:
                break
            if clock() > deadline:
                self.safe_stop()
                raise PlantError(
                    f"drive of axis {', '.join(waiting)} not ready (pin {waiting[0]}.enabled "
                    f"still false) {timeout} s after enable (hal.enable_timeout)"
                )
            self._raise_on_fault("during enable")
            self.beat()
            sleep(self.ts)
        self.enabled = True
        self._measured_k = -1

    def hold(self) -> None:
        """Between samples (sample 0 waiting for the axis nodes): check the drives, beat on.

        Raises:
            PlantError: a drive reports a fault or dropped its ready signal (made safe first).
        """
        self._raise_on_fault(f"waiting for sample {self.k}")
        self.beat()

    def expect(self, bounds: list[tuple[float, float, float]] | None) -> None:
        """Write r(k) and its limit for the HAL side's following-error trip.

        Args:
            bounds: Per axis (r in mm, the plant's limit in mm, v_r in mm/s) of the newest
                sample, or None while no reference is known (the measured positions and the
                hold limits are written: the axes must stay where they are).
        """
        if bounds is None:
            positions, _ = self.measure()
            bounds = [(y, limit, 0.0) for y, limit in zip(positions, self.hold_limits,
                                                         strict=True)]
        for axis, (position, limit, velocity) in zip(self.axis_names, bounds, strict=True):
            self.port[f"{axis}.reference"] = position
            self.port[f"{axis}.ferror-limit"] = limit + abs(velocity) * self.ts

    def safe_stop(self) -> None:
        """0 V on every command, every enable and the watchdog enable dropped (idempotent)."""
        if self.closed:
            return
        for axis in self.axis_names:
            self.port[f"{axis}.command"] = 0.0
            self.port[f"{axis}.enable"] = False
        self.port["watchdog-enable"] = False
        self.enabled = False

    def outputs(self) -> list[float]:
        """Return the command pins' voltages (0 after a safe stop), V."""
        return [float(self.port[f"{a}.command"]) for a in self.axis_names]

    def close(self) -> None:
        """Leave the machine safe and remove the component (idempotent)."""
        if self.closed:
            return
        self.safe_stop()
        self.closed = True
        if self._on_close is not None:
            self._on_close()

    # ------------------------------------------------------------------ the servo clock
    def servo_count(self) -> int | None:
        """Return the servo thread's period count (None without ``servo_clock``)."""
        return int(self.port["servo-count"]) if self.servo_clock else None

    def servo_edge(self, *, timeout: float,
                   clock: Callable[[], float] = time.monotonic) -> float | None:
        """Poll ``servo-count`` until it advances; return the monotonic time it did (s).

        Busy-waits (a servo period is a millisecond, once at start-up). Returns None when the
        count does not advance within ``timeout`` s (the thread is not running, or the pin is not
        wired): the supervisor then faults on the standing count.
        """
        start = self.servo_count()
        deadline = clock() + timeout
        while clock() < deadline:
            if self.servo_count() != start:
                return clock()
        return None

    # ------------------------------------------------------------------ sampling
    def measure(self) -> tuple[list[float], list[float]]:
        """Return the measured positions (mm) and velocities (mm/s) of sample k."""
        if self._measured_k != self.k:
            positions = [float(self.port[f"{a}.position-fb"]) for a in self.axis_names]
            if self.velocity_feedback:
                velocities = [float(self.port[f"{a}.velocity-fb"]) for a in self.axis_names]
            elif self._measured_k < 0:
                velocities = [0.0] * len(positions)
            else:
                velocities = [(p - q) / self.ts
                              for p, q in zip(positions, self._positions, strict=True)]
            self._positions, self._velocities = positions, velocities
            self._measured_k = self.k
        return list(self._positions), list(self._velocities)

    def advance(self, commands: list[float]) -> list[float]:
        """Check the drives, write u(k) (V, axis order), move to k+1; return the applied commands.

        Raises:
            PlantError: a command is NaN or the count is wrong, the machine is not enabled, or a
                drive reports a fault or dropped its ready signal (the machine is made safe first).
        """
        if len(commands) != len(self.axis_names):
            raise PlantError(f"got {len(commands)} commands for {len(self.axis_names)} axes")
        for name, u in zip(self.axis_names, commands, strict=True):
            if not math.isfinite(u):
                self.safe_stop()
                raise PlantError(f"command of axis {name} at sample {self.k} is {u}")
        if not self.enabled:
            raise PlantError(f"HAL machine not enabled at sample {self.k} (enable handshake)")
        self._raise_on_fault(f"at sample {self.k}")
        applied = [min(max(u, -self.saturation), self.saturation) for u in commands]
        for axis, u in zip(self.axis_names, applied, strict=True):
            self.port[f"{axis}.command"] = u
        self.beat()
        self.k += 1
        return applied

    def _raise_on_fault(self, when: str) -> None:
        for axis in self.axis_names:
            if self.enabled and self.port[f"{axis}.ferror-fault"]:
                self.safe_stop()
                raise PlantError(f"HAL following-error trip on axis {axis} {when} (pin "
                                 f"{axis}.ferror-fault: |reference - position-fb| beyond "
                                 f"{axis}.ferror-limit in the servo thread)")
        if self.enabled and self.port["safety-fault"]:
            self.safe_stop()
            raise PlantError(f"HAL safety chain tripped {when} (pin safety-fault)")
        for axis in self.axis_names:
            if self.port[f"{axis}.fault"]:
                self.safe_stop()
                raise PlantError(f"drive fault on axis {axis} {when} (pin {axis}.fault true)")
            if self.enabled and not self.port[f"{axis}.enabled"]:
                self.safe_stop()
                raise PlantError(f"drive of axis {axis} dropped ready {when} "
                                 f"(pin {axis}.enabled false)")
