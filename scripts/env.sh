# Source this file: activates .venv and sources install/setup.bash (as on a ROS machine,
# where `source /opt/ros/jazzy/setup.bash` comes first). Used by the other scripts.
_tt_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$_tt_root/.venv/bin/activate"
# shellcheck disable=SC1091
[ -f "$_tt_root/install/setup.bash" ] && source "$_tt_root/install/setup.bash"
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
unset _tt_root
