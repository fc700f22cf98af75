#!/usr/bin/env bash
# Play a recorded bag with its /clock, for ros2 topic echo, rviz2 or Foxglove:
#   scripts/replay.sh BAG [extra ros2 bag play args]
set -euo pipefail
bag="${1:?usage: replay.sh BAG [ros2 bag play args]}"; shift
command -v ros2 >/dev/null || { echo "replay.sh: ros2 not found: source /opt/ros/jazzy/setup.bash" >&2; exit 2; }
[[ -f "$bag/metadata.yaml" ]] || { echo "replay.sh: $bag is not a rosbag2 bag (no metadata.yaml)" >&2; exit 2; }
# --clock publishes /clock from the bag's timestamps (100 Hz); the recorded /clock is left out
# so there is one clock (rosbag2 PR #1646 does the same; explicit here for any Jazzy build).
exec ros2 bag play "$bag" --clock 100 --exclude-topics /clock "$@"
