#!/usr/bin/env bash
# Optional: add LinuxCNC HAL for the plant's `backend: hal`. Installs Debian's
# linuxcnc-uspace (no recommends: no RT kernel, no GUI; about 270 MB) and makes its `hal` module
# importable in the project's venv through a .pth file pointing at a folder with links to just
# hal.py and _hal*.so (the whole dist-packages would drag in Debian's old numpy). The module is
# built for CPython 3.11, so the venv must be 3.11. Idempotent.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
dist=/usr/lib/python3/dist-packages
if ! command -v halcmd >/dev/null || [ ! -f "$dist/hal.py" ]; then
  echo "install_hal: installing linuxcnc-uspace (Debian)"
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo=sudo
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
    linuxcnc-uspace linuxcnc-uspace-dev > /dev/null
fi
[ -x .venv/bin/python ] || bash scripts/setup.sh
version="$(.venv/bin/python -c 'import sys; print(f"{sys.version_info.major}.{sys.version_info.minor}")')"
so=("$dist"/_hal.cpython-*.so)
if [ "$version" != "3.11" ] || [ ! -f "${so[0]}" ]; then
  echo "install_hal: the hal module is built for CPython 3.11 (${so[0]}); the venv is $version" >&2
  exit 1
fi
shim="$root/.venv/linuxcnc-hal"
mkdir -p "$shim"
ln -sf "$dist/hal.py" "${so[0]}" "$shim/"
site="$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
echo "$shim" > "$site/linuxcnc_hal.pth"
.venv/bin/python -c 'import hal, rclpy; print("install_hal: hal importable in .venv")'
