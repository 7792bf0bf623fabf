#!/usr/bin/env bash
# README command 2 (and what .ci/run calls): set everything up from nothing, lint, type-check
# and run every test. Tests that start ROS processes run in a private network namespace with
# loopback only, so DDS never leaves the machine. Extra arguments go to pytest.
# CNC_WITH_HAL=1 also installs LinuxCNC HAL (scripts/install_hal.sh) so the HAL tests run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
# LinuxCNC HAL for the plant's hal backend (optional; its tests skip without it). CI sets this.
if [ "${CNC_WITH_HAL:-0}" = 1 ]; then bash scripts/install_hal.sh; fi
# iptables for the packet-loss tests between the tests' own network namespaces (root only).
bash scripts/install_net_tools.sh
source scripts/env.sh
echo "== ruff"
ruff check .
echo "== mypy"
mypy src/cnc_common/cnc_common src/cnc_sim_plant/cnc_sim_plant src/cnc_axis_control/cnc_axis_control \
  src/cnc_interpolator/cnc_interpolator src/cnc_identification/cnc_identification \
  src/cnc_view/cnc_view tools/cnc_tools
# Two phases (arguments given: one pytest run with them). First every test not marked `graph`
# (the packages' src/*/test, with a few lockstep graph tests, and the ROS-free tests of test/) on
# pytest-xdist workers (CNC_TEST_WORKERS, default 3; 0: one process); each worker has its own
# ROS_DOMAIN_ID (conftest.py) and a file's tests stay on one worker. Then the graph tests of
# test/ (test/conftest.py marks them) in one process: they run real-time loops, HAL and races
# between live parameter calls and a lockstep graph, which other workers' load would disturb.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ "$#" -gt 0 ]; then
  echo "== pytest $* (in a loopback-only network namespace)"
  exec unshare -n bash -c 'ip link set lo up && exec "$@"' _ python -m pytest "$@"
fi
workers="${CNC_TEST_WORKERS:-3}"
xdist=""
if [ "$workers" != 0 ]; then xdist="-n $workers --dist loadfile"; fi
exec unshare -n bash -c '
ip link set lo up
echo "== pytest -m \"not graph\" (in a loopback-only network namespace, workers: $1)"
python -m pytest $2 -m "not graph"; parallel=$?
echo "== pytest -m graph (the graph tests, one process)"
python -m pytest -m graph; graph=$?
[ "$parallel" = 0 ] && [ "$graph" = 0 ]' _ "$workers" "$xdist"
