# Source this for a shell in the workspace environment (what install/setup.bash gives, plus the
# venv's message packages and the tools, which scripts/setup.sh installs into the venv as the
# cnc command). DDS discovery stays on this machine.
_cnc_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_cnc_root/.venv/bin/activate" ]; then
  echo "env.sh: $_cnc_root/.venv is missing: run \`bash scripts/setup.sh\` first" >&2
  unset _cnc_root
  return 1 2>/dev/null || exit 1
fi
source "$_cnc_root/.venv/bin/activate"
for _pkg in cnc_common cnc_sim_plant cnc_axis_control cnc_interpolator cnc_identification cnc_view; do
  # colcon --symlink-install: build/<pkg> links to the sources (what its develop hook adds).
  PYTHONPATH="$_cnc_root/build/$_pkg${PYTHONPATH:+:$PYTHONPATH}"
  AMENT_PREFIX_PATH="$_cnc_root/install/$_pkg${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
done
export PYTHONPATH  # the tools (cnc_tools, the cnc command) are installed in .venv
export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:$VIRTUAL_ENV"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# Fast DDS: UDP on loopback only, no shared memory (config/dds/fastdds_localhost_udp.xml).
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_cnc_root/config/dds/fastdds_localhost_udp.xml}"
unset _cnc_root _pkg
