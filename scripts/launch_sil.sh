#!/usr/bin/env bash
# Start the tractor SIL as real ROS 2 nodes and record every contract topic to an MCAP bag.
#
#   source /opt/ros/jazzy/setup.bash && source install/setup.bash
#   scripts/launch_sil.sh [SCENARIO] [BAG_DIR]     # defaults: n_shape, runs/ros-<time>/bag
#
# Ctrl-C (or SIGTERM) stops the nodes and the recorder with SIGINT, so the bag is closed and
# playable. Each process runs in its own process group: background jobs of a non-interactive
# script ignore SIGINT, so the signal is sent to the group (see shared/ROS2_NOTES.md).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
scenario="${1:-n_shape}"
bag="${2:-runs/ros-$(date +%Y%m%d-%H%M%S)/bag}"
params="${TRACTOR_SIL_PARAMS:-$here/config/tractor.yaml}"
scenario_file="$scenario"
[[ "$scenario_file" == *.yaml ]] || scenario_file="$here/config/scenarios/$scenario.yaml"

command -v ros2 >/dev/null || { echo "launch_sil.sh: ros2 not found: source /opt/ros/jazzy/setup.bash and install/setup.bash" >&2; exit 2; }
[[ -f "$params" ]] || { echo "launch_sil.sh: parameter file $params not found" >&2; exit 2; }
[[ -f "$scenario_file" ]] || { echo "launch_sil.sh: scenario file $scenario_file not found" >&2; exit 2; }
mkdir -p "$(dirname "$bag")"

topics=(/tractor/odom /tractor/joint_states /tractor/reference /tractor/reference_twist
        /tractor/planned_path /tractor/cmd/drive /tractor/cmd/steer /tractor/controller/status /clock)
pids=()
start() { setsid "$@" & pids+=("$!"); }

start ros2 bag record -s mcap -o "$bag" "${topics[@]}"
sleep 1  # let the recorder discover the topics before the latched path is published
start ros2 run tractor_dynamics dynamics_node --ros-args --params-file "$params" \
  -p scenario_file:="$scenario_file" -p use_sim_time:=false
start ros2 run tractor_path_planner planner_node --ros-args --params-file "$params" \
  -p scenario_file:="$scenario_file" -p use_sim_time:=true
start ros2 run tractor_fuzzy_pid controller_node --ros-args --params-file "$params" -p use_sim_time:=true

stop() {
  trap - INT TERM
  echo "launch_sil.sh: stopping (bag: $bag)" >&2
  for ((i=${#pids[@]}-1; i>=0; i--)); do kill -INT -- "-${pids[i]}" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done  # 10 s each
    kill -TERM -- "-$pid" 2>/dev/null || true
  done
  wait 2>/dev/null || true
  echo "launch_sil.sh: bag closed: $bag (inspect: ros2 bag info $bag; report: tractor-sil report $bag)" >&2
}
trap stop INT TERM
echo "launch_sil.sh: running $scenario, recording to $bag; Ctrl-C to stop" >&2
wait -n "${pids[@]}" || true
stop
