#!/usr/bin/env bash
# Start the tractor SIL as real ROS 2 nodes and record every contract topic to an MCAP bag.
#
#   source /opt/ros/jazzy/setup.bash && source install/setup.bash
#   scripts/launch_sil.sh [--rtf X] [--duration S] [--realism NAME|FILE] [--controller NAME]
#                         [--feasible-blends] [--program NAME|FILE] [--localisation direct|robot_localization]
#                         [--command-interface float64|ackermann|twist|isobus]
#                         [--until-stopped] [--disengaged] [SCENARIO] [BAG_DIR]
#   scripts/launch_sil.sh --program NAME|FILE [options] [BAG_DIR]      (or [SCENARIO BAG_DIR])
#       SCENARIO   name in config/scenarios (of this source tree) or a YAML path (default n_shape; straight with --program)
#       BAG_DIR    bag to create (default runs/ros-<time>/bag)
#       --rtf X    simulated seconds per wall second (default 1; 5 runs a 400 s scenario in 80 s)
#       --duration S   stop after S simulated seconds (default: when the scenario is done:
#                      trajectory + settle_time, as `tractor-sil run` does)
#       --realism NAME|FILE  the world's imperfections: config/realism/NAME.yaml (ideal, rtk, field, servo)
#       --controller NAME    paper, improved, pure_pursuit or stanley (default: the parameter file's)
#       --feasible-blends    lengthen the blends the tractor cannot follow (as `tractor-sil run`)
#       --program NAME|FILE  play the excitation programme config/excitation/NAME.yaml instead of
#                      tracking (controller: excitation; docs/identification.md); lasts the programme.
#                      It follows no scenario: one argument is the BAG_DIR; with two, the first is
#                      the scenario whose start pose (and planned path, in the bag) the run takes
#       --until-stopped  run until Ctrl-C instead
#       --disengaged   start as a real tractor does: zero commands and the reference held at its
#                      start until `ros2 service call /tractor/controller/engage std_srvs/srv/SetBool
#                      "{data: true}"` (controller_node.engage_on_start false, planner_node.wait_for_engage true)
#       --localisation direct|robot_localization  direct (default): the controller reads the
#                      dynamics' /tractor/odom; robot_localization: the dynamics publishes a real
#                      tractor's raw sensors (NavSatFix, Imu, wheel odometry), ekf_node and
#                      navsat_transform_node (config/localisation/) fuse them, the controller
#                      reads /odometry/filtered and the ekf publishes odom -> base_link
#       --command-interface float64|ackermann|twist|isobus  what the controller sends and the
#                      simulated tractor obeys (default: the parameter file's); isobus also starts
#                      guidance_bridge_node (config/isobus.yaml): ISO 11783-7 curvature commands on
#                      a CAN bus (python-can udp_multicast, this machine only, UDP port 6300 +
#                      ROS_DOMAIN_ID) to the dynamics node's simulated steering ECU
#   Environment: TRACTOR_SIL_CONFIG_DIR=DIR (default this tree's config/), TRACTOR_SIL_PARAMS=FILE
#   (default DIR/tractor.yaml).
#
# Exit status: 0 the run finished (or Ctrl-C) and the bag is closed; 1 a node failed, also
# while stopping (named); 2 bad arguments or parameter file (checked before anything starts).
#
# Each process runs in its own process group: the stop sends SIGINT to each group (the
# recorder needs SIGINT to close the bag; a node stops by itself and exits 0), waits, then
# escalates to SIGTERM and SIGKILL. Background jobs of a non-interactive script ignore SIGINT
# until they install their handler, so a process still starting up when the Ctrl-C comes is
# told again each second: a stop right after the start is as quick as any. A Ctrl-C is handled from the first line on; further Ctrl-C
# during the stop are ignored, so a second one cannot leave the recorder or a node running.
# The stop does not depend on stdout: SIGPIPE is ignored and every message is written so that
# a closed stdout (`... | tee log`, tee ended by the same Ctrl-C) cannot end the script.
set -euo pipefail
trap '' PIPE

say() { printf '%s\n' "launch_sil.sh: $*" >&2 2>/dev/null || true; }

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
rtf=1.0
duration=0
realism=ideal
localisation=direct
command_interface=""
controller=""
feasible_blends=""
program=""
self_stop=true
disengaged=""
positional=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rtf|--duration|--realism|--controller|--program)
      [[ $# -ge 2 ]] || { say "$1 needs a value (see --help)"; exit 2; }
      case "$1" in
        --rtf) rtf="$2" ;;
        --duration) duration="$2" ;;
        --realism) realism="$2" ;;
        --controller) controller="$2" ;;
        --program) program="$2" ;;
      esac
      shift 2 ;;
    --feasible-blends) feasible_blends=true; shift ;;
    --until-stopped) self_stop=false; shift ;;
    --disengaged) disengaged=true; shift ;;
    --localisation)
      [[ $# -ge 2 ]] || { say "$1 needs direct or robot_localization (see --help)"; exit 2; }
      localisation="$2"; shift 2 ;;
    --command-interface)
      [[ $# -ge 2 ]] || { say "$1 needs float64, ackermann, twist or isobus (see --help)"; exit 2; }
      command_interface="$2"; shift 2 ;;
    -h|--help) sed -n '2,37p' "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) say "unknown option $1 (see --help)"; exit 2 ;;
    *) positional+=("$1"); shift ;;
  esac
done
[[ ${#positional[@]} -le 2 ]] || { say "unexpected argument ${positional[2]} (expected [SCENARIO] [BAG_DIR]; see --help)"; exit 2; }
if [[ -n "$program" && -n "$controller" && "$controller" != excitation ]]; then
  say "--program: plays with --controller excitation only (or without --controller), not with --controller $controller"; exit 2
fi
# An excitation programme follows no path: a single argument is its bag, and its scenario (only
# the start pose is used) is the straight line, whose plan has no corners to warn about.
if [[ -n "$program" && ${#positional[@]} -eq 1 ]]; then
  positional=(straight "${positional[0]}")
fi
scenario="${positional[0]:-$([[ -n "$program" ]] && echo straight || echo n_shape)}"
bag="${positional[1]:-runs/ros-$(date +%Y%m%d-%H%M%S)/bag}"
what="$scenario"  # what runs, for the messages
if [[ -n "$program" ]]; then
  what="$(basename "$program")"
  what="excitation programme ${what%.y*ml}"
fi
config="${TRACTOR_SIL_CONFIG_DIR:-$here/config}"  # the config folder tractor-sil uses
params="${TRACTOR_SIL_PARAMS:-$config/tractor.yaml}"
scenario_file="$scenario"
[[ "$scenario_file" == *.yaml || "$scenario_file" == *.yml ]] || scenario_file="$config/scenarios/$scenario.yaml"

names=()
pids=()
statuses=()
stopping=false
failed=""
stop() {
  trap '' INT TERM  # a second Ctrl-C must not cut the stop short
  $stopping && return
  stopping=true
  say "stopping (bag: $bag)"
  local i
  # The dynamics (started last) first, so no odometry is left unanswered, then the planner and
  # the controller together, then the recorder, which closes the bag.
  for ((i=${#pids[@]}-1; i>=1; i--)); do
    signal_group "$i"
    [[ "${names[i]}" == dynamics_node ]] && stop_one "$i"
  done
  for ((i=${#pids[@]}-1; i>=1; i--)); do [[ "${names[i]}" == dynamics_node ]] || stop_one "$i"; done
  if [[ ${#pids[@]} -gt 0 ]]; then signal_group 0; stop_one 0; fi
}
signal_group() { kill -INT -- "-${pids[$1]}" 2>/dev/null || true; }
stop_one() {  # wait up to 10 s after SIGINT, then SIGTERM, then SIGKILL the process group
  local i="$1" pid="${pids[$1]}" k status=0 forced=""
  [[ -z "${statuses[i]:-}" ]] || return 0  # it ended before the stop (and was waited for)
  for k in $(seq 100); do
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
    # A process still starting up has not installed its handler yet, and a background job
    # ignores SIGINT until then: say it again each second (the recorder only until its bag
    # exists; once it records, a second SIGINT is not what it expects).
    if (( k % 10 == 0 )) && [[ "${names[i]}" != recorder || ! -e "$bag" ]]; then signal_group "$i"; fi
  done
  if kill -0 "$pid" 2>/dev/null; then
    forced="did not stop within 10 s of SIGINT"
    kill -TERM -- "-$pid" 2>/dev/null || true
    for k in $(seq 30); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL -- "-$pid" 2>/dev/null || true
  fi
  wait "$pid" 2>/dev/null || status=$?
  statuses[i]=$status
  if [[ -n "$forced" ]]; then
    failed+="${failed:+; }${names[i]} $forced"
  elif [[ "$status" -ne 0 ]]; then
    failed+="${failed:+; }${names[i]} exited with status $status"
  fi
}
final_status() { [[ -z "$failed" ]] && echo 0 || echo 1; }

summary() {
  local count i line=""
  for i in "${!pids[@]}"; do line+="${line:+, }${names[i]} ${statuses[i]:-?}"; done
  [[ -z "$line" ]] || say "exit statuses: $line"
  [[ -z "$failed" ]] || say "failed: $failed"
  [[ -d "$bag" ]] || return 0
  count="$(sed -n 's/^  message_count: //p' "$bag/metadata.yaml" 2>/dev/null | head -n 1)"
  say "$what: bag closed: $bag (${count:-?} messages); inspect: ros2 bag info $bag; report: tractor-sil report $bag"
}

# From here on a Ctrl-C stops whatever has started (nothing yet: the script just ends).
trap 'stop; summary; exit "$(final_status)"' INT TERM

command -v ros2 >/dev/null || { say "ros2 not found: source /opt/ros/jazzy/setup.bash and install/setup.bash"; exit 2; }
[[ -f "$params" ]] || { say "parameter file $params not found"; exit 2; }
[[ -f "$scenario_file" ]] || { say "scenario file $scenario_file not found"; exit 2; }
realism_file="$realism"
[[ "$realism_file" == *.yaml || "$realism_file" == *.yml ]] || realism_file="$config/realism/$realism.yaml"
if [[ ! -f "$realism_file" ]]; then
  profiles=("$config"/realism/*.yaml); profiles=("${profiles[@]##*/}"); profiles=("${profiles[@]%.yaml}")
  hint="$(python3 -c 'import difflib, sys; m = difflib.get_close_matches(sys.argv[1], sys.argv[2:], 1, 0.6); print(f" (did you mean {m[0]}?)" if m else "")' "$realism" "${profiles[@]}")"
  say "realism profile $realism_file not found$hint (profiles: ${profiles[*]})"; exit 2
fi
[[ ! -e "$bag" ]] || { say "$bag exists already; give another BAG_DIR"; exit 2; }
case "$localisation" in
  direct|robot_localization) ;;
  *) say "--localisation: expected direct or robot_localization, got '$localisation'"; exit 2 ;;
esac
case "$command_interface" in
  ""|float64|ackermann|twist|isobus) ;;
  *) say "--command-interface: expected float64, ackermann, twist or isobus, got '$command_interface'"; exit 2 ;;
esac
if [[ "$localisation" == robot_localization ]]; then
  ros2 pkg prefix robot_localization >/dev/null 2>&1 \
    || { say "--localisation robot_localization: the ROS package robot_localization is not installed"; exit 2; }
fi
# The same checks as `tractor-sil run` (one line naming the file and key), before anything starts.
check=(python3 -m tractor_sil.cli.launch_check check "$params" "$scenario_file" --real-time-factor "$rtf" --duration "$duration"
       --realism "$realism_file")
[[ -z "$controller" ]] || check+=(--controller "$controller")
[[ -z "$feasible_blends" ]] || check+=(--feasible-blends)
[[ -z "$command_interface" ]] || check+=(--command-interface "$command_interface")
[[ "$localisation" != robot_localization ]] || check+=(--driver-sensors)
program_file=""
if [[ -n "$program" ]]; then  # an excitation programme: the controller plays it, the run lasts it
  program_file="$program"
  [[ "$program_file" == *.yaml || "$program_file" == *.yml ]] || program_file="$config/excitation/$program.yaml"
  [[ -f "$program_file" ]] || { say "excitation programme $program_file not found"; exit 2; }
  program_file="$(cd "$(dirname "$program_file")" && pwd)/$(basename "$program_file")"
  check+=(--program "$program_file")
  controller=excitation
fi
"${check[@]}" || exit 2
if [[ -n "$program_file" && "$duration" == 0 ]]; then
  duration="$(python3 -m tractor_sil.cli.launch_check duration "$params" "$program_file")"
fi
mkdir -p "$(dirname "$bag")"

topics=($(python3 -m tractor_sil.cli.launch_check topics))
if [[ "$localisation" == robot_localization ]]; then
  topics+=(/tractor/gps/fix /tractor/imu/data /tractor/wheel/odometry /tf_static /odometry/filtered /odometry/gps)
fi
start() { local name="$1"; shift; setsid "$@" & pids+=("$!"); names+=("$name"); }

recorder_qos="$(dirname "$bag")/recorder_qos.yaml"  # a queue deep enough for a loaded machine
python3 -m tractor_sil.cli.launch_check recorder-qos >"$recorder_qos"
# zstd_fast: zstd chunk compression inside the MCAP file (ros2 bag and Foxglove read it as it is)
start recorder ros2 bag record -s mcap --storage-preset-profile zstd_fast --qos-profile-overrides-path "$recorder_qos" -o "$bag" "${topics[@]}"
# Wait until the recorder has subscribed (it prints this once its subscriptions exist), so the
# latched topics published at start-up are in the bag; bounded, and the recorder must live.
for _ in $(seq 100); do
  kill -0 "${pids[0]}" 2>/dev/null || { say "ros2 bag record exited at start"; exit 1; }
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
interface_values=""
can_port=$(( 6300 + ${ROS_DOMAIN_ID:-0} ))  # the ISOBUS of this graph: two graphs on one machine stay apart
[[ -z "$command_interface" ]] || interface_values=", command_interface: $command_interface"
[[ "$command_interface" != isobus ]] || interface_values+=", can_port: $can_port"
cat >"$overrides" <<EOF
dynamics_node:
  ros__parameters: {scenario_file: "$scenario_file", use_sim_time: false, real_time_factor: $rtf, wait_for_subscribers: $waiters$sensors$interface_values}
planner_node:
  ros__parameters: {scenario_file: "$scenario_file", use_sim_time: true, exit_when_done: $self_stop, run_duration: $duration, wait_for_subscribers: 2${feasible_blends:+, feasible_blends: true}${disengaged:+, wait_for_engage: true}}
controller_node:
  ros__parameters: {use_sim_time: true, wait_for_subscribers: 1${controller:+, controller: "$controller"}${program_file:+, excitation_program: "$program_file"}${command_interface:+, command_interface: $command_interface}${disengaged:+, engage_on_start: false}}
guidance_bridge_node:
  ros__parameters: {use_sim_time: true, can_port: $can_port}
EOF
controller_remap=()
if [[ "$localisation" == robot_localization ]]; then
  controller_remap=(-r /tractor/odom:=/odometry/filtered)
  start ekf_node ros2 run robot_localization ekf_node --ros-args -r __node:=ekf_filter_node \
    --params-file "$config/localisation/ekf.yaml"
  start navsat_transform ros2 run robot_localization navsat_transform_node --ros-args -r __node:=navsat_transform \
    --params-file "$config/localisation/navsat.yaml" -r imu:=/tractor/imu/data -r gps/fix:=/tractor/gps/fix
fi
if [[ "$command_interface" == isobus ]]; then  # the guidance system on the ISOBUS, before the ECU's dynamics
  start guidance_bridge_node ros2 run tractor_driver guidance_bridge_node --ros-args --params-file "$params" \
    --params-file "$config/isobus.yaml" --params-file "$overrides"
fi
# The dynamics starts last and holds the clock until the controller and the recorder subscribe;
# the controller subscribes its odometry once the recorder has its commands' topics.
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

say "running $what at ${rtf}x real time, recording to $bag; Ctrl-C to stop"
# Wait for the first process to end: the planner ending with status 0 is the run being done;
# anything else is a failure, named.
ended_pid=""
set +e
wait -n -p ended_pid "${pids[@]}"
first=$?
set -e
ended=""
for i in "${!pids[@]}"; do
  if [[ "${pids[i]}" == "$ended_pid" ]]; then ended="${names[i]}"; statuses[i]=$first; fi
done
if [[ "$ended" == planner_node && $first -eq 0 ]]; then
  say "$what done"
else
  say "${ended:-a process} exited with status $first; stopping the others"
  failed="${ended:-a process} exited with status $first"
fi
stop
summary
exit "$(final_status)"
