# Source this file: activates .venv and sources install/setup.bash (as on a ROS machine,
# where `source /opt/ros/jazzy/setup.bash` comes first). Without ros2cli (not on PyPI) it defines
# a minimal `ros2 run PKG EXE [ARGS]` that finds EXE exactly as ros2 run does: through the ament
# index, in <prefix>/lib/PKG/.
_tt_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$_tt_root/.venv/bin/activate"
if [ -f "$_tt_root/install/setup.bash" ]; then
  _tt_u=$(set +o | grep nounset); set +u
  # shellcheck disable=SC1091
  source "$_tt_root/install/setup.bash"
  eval "$_tt_u"; unset _tt_u
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# ros2cli from ../shared/ros-extras finds its own verbs through the venv's ament index
if [ -x "$VIRTUAL_ENV/bin/ros2" ]; then
  export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV"
fi
if ! command -v ros2 >/dev/null 2>&1; then
  ros2() {
    if [ "${1:-}" != run ] || [ $# -lt 3 ]; then
      echo 'this shim only does: ros2 run PKG EXECUTABLE [ARGS...]' >&2; return 2
    fi
    local prefix
    prefix=$(python -c 'import sys; from ament_index_python.packages import get_package_prefix; print(get_package_prefix(sys.argv[1]))' "$2") || return 1
    "$prefix/lib/$2/$3" "${@:4}"
  }
fi
unset _tt_root
