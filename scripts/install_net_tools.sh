#!/usr/bin/env bash
# For the two-host network tests (test/test_network_split.py): iptables, which drops a share of
# the packets inside the tests' own network namespaces (tc netem is not available on these
# machines). Installs Debian's iptables when it is missing and we are root (CI); otherwise
# does nothing and the loss tests skip, saying why. Idempotent.
set -euo pipefail
if command -v iptables >/dev/null; then exit 0; fi
if [ "$(id -u)" -ne 0 ]; then
  echo "install_net_tools: not root: the packet-loss tests will skip (no iptables)"
  exit 0
fi
echo "install_net_tools: installing iptables (Debian)"
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends iptables > /dev/null
