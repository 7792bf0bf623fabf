#!/usr/bin/env bash
# For `cnc rt-check` (cnc_tools.benchmark.rtcheck): cyclictest, from Debian's rt-tests, which
# measures the machine's own wake-up latency floor beside the graph's sample clock. Installs it
# when it is missing and we are root; otherwise says how and does nothing (rt-check then
# refuses with the same hint). Idempotent.
set -euo pipefail
if command -v cyclictest >/dev/null; then exit 0; fi
if [ "$(id -u)" -ne 0 ]; then
  echo "install_rt_tools: not root: install cyclictest with 'sudo apt-get install rt-tests'"
  exit 0
fi
echo "install_rt_tools: installing rt-tests (cyclictest, Debian)"
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends rt-tests > /dev/null
