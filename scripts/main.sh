#!/usr/bin/env bash
# The main job: set up from nothing, then for the four tracking laws run the paper scenario
# (q(0) = 0, S-curve 0 -> (5, 15) m in 10 s, |omega| <= 1 rad/s) closed loop over ROS topics in
# sim time -- trajectory_publisher, flatness_controller, plant_simulator and recorder in one
# process -- record an MCAP bag under ./bags, analyse it from the bag (Table 3 beside the paper's
# values) and draw its figures under ./bags/<bag>/plots. A failing run stops the job with its
# error on stderr.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-17}
for controller in paper flat optimal mpc; do
  echo "== paper scenario, controller: $controller =="
  ros2 run tractor_trailer_ros demo --scenario paper --controller "$controller" --output bags \
    --plots-in-bag
  echo
done
