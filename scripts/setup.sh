#!/usr/bin/env bash
# Set the workspace up from nothing: the venv with the pinned requirements, then colcon build.
# Idempotent: the pip step is skipped while requirements.txt is unchanged.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
python="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $("$python" --version)"
  "$python" -m venv .venv
fi
stamp=.venv/.requirements.sha256
want="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing requirements.txt into .venv"
  .venv/bin/pip install --quiet --upgrade pip
  .venv/bin/pip install --quiet -r requirements.txt
  echo "$want" > "$stamp"
fi
echo "setup: colcon build"
export AMENT_PREFIX_PATH="$root/.venv"
mkdir -p log
.venv/bin/colcon --log-base log build --symlink-install --base-paths src --build-base build --install-base install \
  > log/colcon-build.txt 2>&1 || { cat log/colcon-build.txt; exit 1; }
echo "setup: done"
