#!/usr/bin/env bash
# The main job: set up from nothing, run the paper scenario closed loop over ROS topics in sim
# time (trajectory publisher, flatness controller, plant simulator, recorder), write an MCAP bag
# under ./bags, and analyse the bag offline (Table 3 beside the paper, plots).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
# shellcheck disable=SC1091
source scripts/env.sh
for controller in paper flat; do
  ros2_run=(simulate --scenario paper --controller "$controller")
  "${ros2_run[@]}"
  echo
done
