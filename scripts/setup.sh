#!/usr/bin/env bash
# Set the workspace up from nothing: the venv with the pinned requirements, the tools as the
# `cnc` command (pip install -e tools), then colcon build. Idempotent: pip runs only when
# requirements.txt or tools/pyproject.toml changed, colcon only when a package's build inputs
# (package.xml, setup.py, setup.cfg, resource/) or colcon.meta changed; --symlink-install makes
# edits to the Python sources live without a rebuild.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
python="${PYTHON:-python3}"
mkdir -p log
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $("$python" --version)"
  "$python" -m venv .venv
fi

# pip, with one progress line per package instead of minutes of silence; the full output goes
# to log/pip-install.txt (printed if pip fails).
pip_install() {
  if ! .venv/bin/pip install --progress-bar off "$@" 2>&1 | tee -a log/pip-install.txt |
      awk '/^(Collecting|Installing collected|Successfully installed|Obtaining)/ {
             print "setup: pip: " $0; fflush() }
           /^Requirement already satisfied: .* \(from -r requirements\.txt \(line/ {
             print "setup: pip: already satisfied: " $4; fflush() }'; then
    cat log/pip-install.txt
    exit 1
  fi
}

stamp=.venv/.requirements.sha256
want="$(cat requirements.txt tools/pyproject.toml | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  : > log/pip-install.txt
  echo "setup: installing requirements.txt into .venv (progress below; log in log/pip-install.txt)"
  pip_install --upgrade pip
  pip_install -r requirements.txt
  echo "setup: installing the tools (the cnc command) into .venv"
  pip_install --no-deps -e tools
  echo "$want" > "$stamp"
fi

# colcon: only when what it installs changed (a new package, entry point or data file).
colcon_stamp=build/.colcon-inputs.sha256
colcon_want="$( { find src \( -name package.xml -o -name setup.py -o -name setup.cfg \
  -o -path '*/resource/*' \) -not -path '*/__pycache__/*' -type f -print0 | sort -z |
  xargs -0 sha256sum; sha256sum colcon.meta; } | sha256sum | cut -d' ' -f1)"
if [ -d install ] && [ "$(cat "$colcon_stamp" 2>/dev/null)" = "$colcon_want" ]; then
  echo "setup: colcon build skipped (no package.xml, setup.py, setup.cfg or resource/ changed)"
else
  echo "setup: colcon build"
  export AMENT_PREFIX_PATH="$root/.venv"
  .venv/bin/colcon --log-base log build --symlink-install --base-paths src --build-base build \
    --install-base install > log/colcon-build.txt 2>&1 || { cat log/colcon-build.txt; exit 1; }
  echo "$colcon_want" > "$colcon_stamp"
fi
# The venv's python finds the packages without env.sh (colcon --symlink-install: build/<pkg>
# holds the package linked to its sources), so .venv/bin/cnc works on its own too.
site="$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
for pkg in src/*/package.xml; do
  echo "$root/build/$(basename "$(dirname "$pkg")")"
done > "$site/cnc_workspace.pth"
# cyclictest for `cnc rt-check` (Debian rt-tests; root only, else it says how).
bash scripts/install_rt_tools.sh
echo "setup: done"
