"""Where the workspace, its install space and the venv are, and the environment nodes need."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = [
    "PACKAGES",
    "ROOT",
    "WorkspaceError",
    "executable",
    "local_dds_environment",
    "node_environment",
]

ROOT = Path(__file__).resolve().parents[3]
INSTALL = ROOT / "install"
# UDP on the loopback interface only, no shared memory (see the file's comment).
DDS_PROFILE = ROOT / "config" / "dds" / "fastdds_localhost_udp.xml"
PACKAGES = ("cnc_common", "cnc_sim_plant", "cnc_axis_control", "cnc_interpolator",
            "cnc_identification")


class WorkspaceError(RuntimeError):
    """The workspace is not built or not where it should be."""


def _site_packages(package: str) -> Path:
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    return INSTALL / package / "lib" / version / "site-packages"


def executable(package: str, name: str) -> Path:
    """Return install/<package>/lib/<package>/<name>, where ``ros2 run`` looks.

    Raises:
        WorkspaceError: the executable is missing (the workspace is not built).
    """
    path = INSTALL / package / "lib" / package / name
    if not path.is_file():
        raise WorkspaceError(f"{path} is missing: build the workspace first (scripts/setup.sh)")
    return path


def node_environment(base: dict[str, str] | None = None) -> dict[str, str]:
    """Return the environment of a node process: what sourcing install/setup.bash gives.

    PYTHONPATH gets every package's site-packages (the tools are installed in the venv),
    AMENT_PREFIX_PATH the install prefixes plus the venv (for the message packages), and DDS
    discovery stays on this host unless the caller already chose a range (and Fast DDS uses UDP
    on loopback only).
    """
    env = dict(os.environ if base is None else base)
    paths = [str(_site_packages(p)) for p in PACKAGES]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    prefixes = [str(INSTALL / p) for p in PACKAGES] + [sys.prefix]
    if env.get("AMENT_PREFIX_PATH"):
        prefixes.append(env["AMENT_PREFIX_PATH"])
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(dict.fromkeys(prefixes))
    env.update(local_dds_environment(env))
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def local_dds_environment(env: Mapping[str, str]) -> dict[str, str]:
    """Return the DDS settings that keep discovery on this host, where ``env`` chose none.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the Fast DDS profile with UDP on loopback only;
    the ``cnc`` command applies them to itself too (its parameter tool and recorder join the
    graph), so it never reaches beyond this machine even when run without scripts/env.sh.
    """
    wanted = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
              "FASTRTPS_DEFAULT_PROFILES_FILE": str(DDS_PROFILE)}
    return {name: value for name, value in wanted.items() if name not in env}
