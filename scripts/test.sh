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
# Two kinds of pytest run at once (arguments given: one pytest run with them).
# - The tests marked `timing` (real time, HAL, live calls raced against a run, measured rates and
#   stop times) run one file after another, a pytest process per file, at normal priority; their
#   real-time nodes run at SCHED_FIFO. A process per file: a test process that hangs in Fast DDS
#   (a known deadlock when remote participants leave while a writer is destroyed) is ended by
#   pytest-timeout's thread method and takes only its own file with it.
# - Beside them every other test (the packages' src/*/test, the lockstep graph tests and the
#   ROS-free tests of test/) runs on pytest-xdist workers (CNC_TEST_WORKERS, default 2; 0: one
#   process) at niceness 15, so that they take only the CPU the timing tests leave; each worker
#   has its own ROS_DOMAIN_ID (conftest.py), a file's tests on one worker.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ "$#" -gt 0 ]; then
  echo "== pytest $* (in a loopback-only network namespace)"
  exec unshare -n bash -c 'ip link set lo up && exec "$@"' _ python -m pytest "$@"
fi
workers="${CNC_TEST_WORKERS:-2}"
xdist=""
if [ "$workers" != 0 ]; then xdist="-n $workers --dist loadfile"; fi
timing_log="$(mktemp -t cnc-timing-tests.XXXXXX.log)"
exec unshare -n bash -c '
ip link set lo up
files=$(python -m pytest -p no:cacheprovider -m timing --collect-only -q | grep "::" | cut -d: -f1 | sort -u)
echo "== pytest -m timing, one process per file, beside the rest (its output follows theirs): $(echo $files)"
(
  status=0
  for file in $files; do
    python -m pytest -p no:cacheprovider -m timing --timeout-method=thread "$file" || status=1
  done
  exit $status
) > "$3" 2>&1 &
timing_pid=$!
echo "== pytest -m \"not timing\" (workers: $1, niceness 15)"
nice -n 15 python -m pytest $2 -m "not timing"; rest=$?
wait "$timing_pid"; timing=$?
echo "== pytest -m timing (output)"
cat "$3"
echo "== timing tests: $([ "$timing" = 0 ] && echo passed || echo FAILED)"
[ "$rest" = 0 ] && [ "$timing" = 0 ]' _ "$workers" "$xdist" "$timing_log"
