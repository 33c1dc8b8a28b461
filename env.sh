# Source me: loopback-only ROS 2 environment for the project venv (README, "The environment").
# A real multi-host deployment overrides ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_DOMAIN_ID.
_exo_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
_exo_venv="${EXO_VENV:-$_exo_root/.venv}"
export VIRTUAL_ENV="$_exo_venv"
export PATH="$_exo_venv/bin:$PATH"
export AMENT_PREFIX_PATH="$_exo_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 90) + 10 ))}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MPLBACKEND="${MPLBACKEND:-Agg}"
unset _exo_root _exo_venv
