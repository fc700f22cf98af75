#!/usr/bin/env bash
# Start the tractor SIL as real ROS 2 nodes and record every contract topic to an MCAP bag.
#
#   source /opt/ros/jazzy/setup.bash && source install/setup.bash
#   scripts/launch_sil.sh [--rtf X] [--duration S] [--realism NAME|FILE] [--until-stopped] [SCENARIO] [BAG_DIR]
#       SCENARIO   name in config/scenarios or a YAML path (default n_shape)
#       BAG_DIR    bag to create (default runs/ros-<time>/bag)
#       --rtf X    simulated seconds per wall second (default 1; 5 runs a 400 s scenario in 80 s)
#       --duration S   stop after S simulated seconds (default: when the scenario is done:
#                      trajectory + settle_time, as `tractor-sil run` does)
#       --realism NAME|FILE  the world's imperfections: config/realism/NAME.yaml (ideal, rtk, field)
#       --until-stopped  run until Ctrl-C instead
#       --localisation direct|robot_localization  direct (default): the controller reads the
#                      dynamics' /tractor/odom; robot_localization: the dynamics publishes a real
#                      tractor's raw sensors (NavSatFix, Imu, wheel odometry), ekf_node and
#                      navsat_transform_node (config/localisation/) fuse them, the controller
#                      reads /odometry/filtered and the ekf publishes odom -> base_link
#   Environment: TRACTOR_SIL_PARAMS=FILE (default config/tractor.yaml).
#
# Exit status: 0 the run finished (or Ctrl-C) and the bag is closed; 1 a node failed (named);
# 2 bad arguments or parameter file (checked before anything starts).
#
# Each process runs in its own process group: background jobs of a non-interactive script
# ignore SIGINT, so the stop sends SIGINT to each group (the recorder needs SIGINT to close
# the bag), waits, then escalates to SIGTERM and SIGKILL. Further Ctrl-C during the stop are
# ignored, so a second Ctrl-C cannot leave the recorder or a node running.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
rtf=1.0
duration=0
realism=ideal
localisation=direct
self_stop=true
positional=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rtf) rtf="${2:?--rtf needs a value}"; shift 2 ;;
    --duration) duration="${2:?--duration needs a value}"; shift 2 ;;
    --until-stopped) self_stop=false; shift ;;
    --realism) realism="${2:?--realism needs a value}"; shift 2 ;;
    --localisation) localisation="${2:?--localisation needs direct or robot_localization}"; shift 2 ;;
    -h|--help) sed -n '2,23p' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) echo "launch_sil.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) positional+=("$1"); shift ;;
  esac
done
scenario="${positional[0]:-n_shape}"
bag="${positional[1]:-runs/ros-$(date +%Y%m%d-%H%M%S)/bag}"
params="${TRACTOR_SIL_PARAMS:-$here/config/tractor.yaml}"
scenario_file="$scenario"
[[ "$scenario_file" == *.yaml || "$scenario_file" == *.yml ]] || scenario_file="$here/config/scenarios/$scenario.yaml"

command -v ros2 >/dev/null || { echo "launch_sil.sh: ros2 not found: source /opt/ros/jazzy/setup.bash and install/setup.bash" >&2; exit 2; }
[[ -f "$params" ]] || { echo "launch_sil.sh: parameter file $params not found" >&2; exit 2; }
[[ -f "$scenario_file" ]] || { echo "launch_sil.sh: scenario file $scenario_file not found" >&2; exit 2; }
realism_file="$realism"
[[ "$realism_file" == *.yaml || "$realism_file" == *.yml ]] || realism_file="$here/config/realism/$realism.yaml"
[[ -f "$realism_file" ]] || { echo "launch_sil.sh: realism profile $realism_file not found" >&2; exit 2; }
[[ ! -e "$bag" ]] || { echo "launch_sil.sh: $bag exists already; give another BAG_DIR" >&2; exit 2; }
case "$localisation" in
  direct|robot_localization) ;;
  *) echo "launch_sil.sh: --localisation: expected direct or robot_localization, got '$localisation'" >&2; exit 2 ;;
esac
if [[ "$localisation" == robot_localization ]]; then
  ros2 pkg prefix robot_localization >/dev/null 2>&1 \
    || { echo "launch_sil.sh: --localisation robot_localization: the ROS package robot_localization is not installed" >&2; exit 2; }
fi
# The same checks as `tractor-sil run` (one line naming the file and key), before anything starts.
python3 -m tractor_sil.config check "$params" "$scenario_file" --real-time-factor "$rtf" --duration "$duration" \
  --realism "$realism_file" || exit 2
mkdir -p "$(dirname "$bag")"

topics=($(python3 -m tractor_sil.config topics))
if [[ "$localisation" == robot_localization ]]; then
  topics+=(/tractor/gps/fix /tractor/imu/data /tractor/wheel/odometry /tf_static /odometry/filtered /odometry/gps)
fi
names=()
pids=()
start() { local name="$1"; shift; setsid "$@" & pids+=("$!"); names+=("$name"); }

start recorder ros2 bag record -s mcap -o "$bag" "${topics[@]}"
# Wait until the recorder has subscribed (it prints this once its subscriptions exist), so the
# latched topics published at start-up are in the bag; bounded, and the recorder must live.
for _ in $(seq 100); do
  kill -0 "${pids[0]}" 2>/dev/null || { echo "launch_sil.sh: ros2 bag record exited at start" >&2; exit 1; }
  [[ -f "$bag/metadata.yaml" || -n "$(ls "$bag" 2>/dev/null)" ]] && break
  sleep 0.1
done
# Per-node values go in a second parameter file: ROS gives a node's own block in a file
# precedence over -p on the command line, so -p could not override the shared file.
overrides="$(dirname "$bag")/launch_overrides.yaml"
waiters=2  # the controller and the recorder
sensors=""
if [[ "$localisation" == robot_localization ]]; then
  waiters=1  # /tractor/odom: the recorder only (the controller reads the ekf's)
  sensors=", driver_sensors: true, publish_odom_tf: false"  # the raw sensors; the ekf's odom -> base_link
fi
cat >"$overrides" <<EOF
dynamics_node:
  ros__parameters: {scenario_file: "$scenario_file", use_sim_time: false, real_time_factor: $rtf, wait_for_subscribers: $waiters$sensors}
planner_node:
  ros__parameters: {scenario_file: "$scenario_file", use_sim_time: true, exit_when_done: $self_stop, run_duration: $duration, wait_for_subscribers: 2}
controller_node:
  ros__parameters: {use_sim_time: true}
EOF
controller_remap=()
if [[ "$localisation" == robot_localization ]]; then
  controller_remap=(-r /tractor/odom:=/odometry/filtered)
  start ekf_node ros2 run robot_localization ekf_node --ros-args -r __node:=ekf_filter_node \
    --params-file "$here/config/localisation/ekf.yaml"
  start navsat_transform ros2 run robot_localization navsat_transform_node --ros-args -r __node:=navsat_transform \
    --params-file "$here/config/localisation/navsat.yaml" -r imu:=/tractor/imu/data -r gps/fix:=/tractor/gps/fix
fi
# The dynamics starts last and holds the clock until the controller and the recorder subscribe.
for node in controller_node planner_node dynamics_node; do
  case "$node" in
    dynamics_node) package=tractor_dynamics ;;
    planner_node) package=tractor_path_planner ;;
    *) package=tractor_fuzzy_pid ;;
  esac
  remap=()
  [[ "$node" == controller_node ]] && remap=("${controller_remap[@]}")
  start "$node" ros2 run "$package" "$node" --ros-args --params-file "$params" --params-file "$realism_file" \
    --params-file "$overrides" "${remap[@]}"
done

stopping=false
stop() {
  trap '' INT TERM  # a second Ctrl-C must not cut the stop short
  stopping=true
  echo "launch_sil.sh: stopping (bag: $bag)" >&2
  local i pid
  # The dynamics (started last) first, so no odometry is left unanswered, then the others.
  for ((i=${#pids[@]}-1; i>=1; i--)); do kill -INT -- "-${pids[i]}" 2>/dev/null || true; stop_one "${pids[i]}"; done
  kill -INT -- "-${pids[0]}" 2>/dev/null || true  # the recorder last: it closes the bag
  stop_one "${pids[0]}"
}
stop_one() {  # wait up to 10 s after SIGINT, then SIGTERM, then SIGKILL the process group
  local pid="$1" k
  for k in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM -- "-$pid" 2>/dev/null || true
    for k in $(seq 30); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL -- "-$pid" 2>/dev/null || true
  fi
  wait "$pid" 2>/dev/null || true
}
trap 'stop; summary; exit 0' INT TERM

summary() {
  local count
  count="$(sed -n 's/^  message_count: //p' "$bag/metadata.yaml" 2>/dev/null | head -n 1)"
  echo "launch_sil.sh: $scenario: bag closed: $bag (${count:-?} messages); inspect: ros2 bag info $bag; report: tractor-sil report $bag" >&2
}

echo "launch_sil.sh: running $scenario at ${rtf}x real time, recording to $bag; Ctrl-C to stop" >&2
# Wait for the first process to end: the planner ending with status 0 is the run being done;
# anything else is a failure, named.
status=0
ended_pid=""
set +e
wait -n -p ended_pid "${pids[@]}"
first=$?
set -e
ended=""
for i in "${!pids[@]}"; do
  [[ "${pids[i]}" == "$ended_pid" ]] && ended="${names[i]}"
done
if [[ "$ended" == planner_node && $first -eq 0 ]]; then
  echo "launch_sil.sh: $scenario done" >&2
else
  echo "launch_sil.sh: ${ended:-a process} exited with status $first; stopping the others" >&2
  status=1
fi
stop
summary
exit "$status"
