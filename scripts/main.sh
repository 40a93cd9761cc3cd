#!/usr/bin/env bash
# The main job: set up from nothing, then for the three tracking laws run the paper scenario
# (q(0) = 0, S-curve 0 -> (5, 15) m in 10 s, |omega| <= 1 rad/s) closed loop over ROS topics in
# sim time -- trajectory_publisher, flatness_controller, plant_simulator and recorder in one
# process -- record an MCAP bag under ./bags, and analyse each bag offline with `analyze`
# (Table 3 beside the paper's values, figures under ./bags/<bag>/plots).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-17}
for controller in paper flat optimal; do
  echo "== paper scenario, controller: $controller =="
  bag=$(ros2 run tractor_trailer_ros demo --scenario paper --controller "$controller" --output bags --json 2>/dev/null \
        | python -c 'import json, sys; print(json.load(sys.stdin)["bag"])')
  ros2 run tractor_trailer_ros analyze "$bag" --controller "$controller" --scenario paper --control-rate 100 \
    --plots "$bag/plots"
  echo "bag: $bag   figures: $bag/plots"
  echo
done
