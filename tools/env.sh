# Source this to enter the built SPEER environment (bin/speer, make and the tests do it for you).
# Order: system ROS if present, the venv, then the colcon install space (speer_msgs, speer).
_speer_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -f /opt/ros/jazzy/setup.bash ] && [ "${SPEER_USE_WHEELS:-0}" != "1" ]; then
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
else
  export AMENT_PREFIX_PATH="$_speer_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
export VIRTUAL_ENV="$_speer_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
if [ -f "$_speer_root/install/local_setup.bash" ]; then
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="$_speer_root/install" source "$_speer_root/install/local_setup.bash"
fi
export SPEER_ROOT="$_speer_root"
unset _speer_root
