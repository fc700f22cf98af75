#!/usr/bin/env bash
# The ROS 2 tests: build a colcon overlay of src/ with the ROS install's Python, then run the
# rclpy node tests and the launcher tests (test/test_ros_nodes.py, test/test_ros_graph.py)
# against it. scripts/test.sh calls this when /opt/ros/jazzy exists; it can also run alone.
#   scripts/test_ros.sh [pytest options]
# Needs: /opt/ros/jazzy (ROS 2 Jazzy), colcon for the system Python (Debian/Ubuntu package
# python3-colcon-common-extensions or colcon; installed here with apt when run as root), pytest
# for the system Python (python3-pytest), and the project's .venv (report/replay of the bags).
# DDS stays on the loopback interface, on a domain of its own.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ros=/opt/ros/jazzy
[[ -f "$ros/setup.bash" ]] || { echo "test_ros.sh: no ROS 2 Jazzy at $ros" >&2; exit 2; }
export TRACTOR_SIL_CLI="${TRACTOR_SIL_CLI:-$root/.venv/bin/tractor-sil}"
[[ -x "$TRACTOR_SIL_CLI" ]] || { echo "test_ros.sh: $TRACTOR_SIL_CLI missing: run scripts/test.sh (it makes .venv)" >&2; exit 2; }

# The ROS Python and its tools first; nothing of the venv.
export PATH="/usr/bin:/bin:/usr/sbin:/sbin"
unset PYTHONPATH PYTHONHOME VIRTUAL_ENV
if ! command -v colcon >/dev/null || ! python3 -c 'import pytest' 2>/dev/null; then
  if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
    echo "test_ros.sh: installing colcon and pytest for the system Python (apt)" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends colcon python3-colcon-ros python3-colcon-python-setup-py \
      python3-colcon-recursive-crawl python3-colcon-package-selection python3-colcon-parallel-executor \
      python3-colcon-output python3-colcon-bash python3-colcon-library-path python3-colcon-metadata \
      python3-colcon-defaults python3-colcon-package-information python3-pytest >/dev/null
  else
    echo "test_ros.sh: needs colcon and pytest for /usr/bin/python3 (apt install python3-colcon-common-extensions python3-pytest)" >&2
    exit 2
  fi
fi
# The nodes' Python dependencies beyond ROS (package.xml's rosdep keys: a field plan's turns need scipy,
# the driver sensors pyproj, the ISOBUS bridge python-can).
node_debs=(python3-scipy python3-pyproj python3-can)
if ! python3 -c 'import scipy, pyproj, can' 2>/dev/null && [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
  echo "test_ros.sh: installing ${node_debs[*]} for the system Python (apt)" >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${node_debs[@]}" >/dev/null \
    || { apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${node_debs[@]}" >/dev/null; }
fi
set +u  # the colcon-generated setup scripts read unset variables
source "$ros/setup.bash"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_cyclonedds_cpp}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 101 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_LOCALHOST_ONLY
export CYCLONEDDS_URI="${CYCLONEDDS_URI:-<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces><AllowMulticast>false</AllowMulticast></General></Domain></CycloneDDS>}"

overlay="$(mktemp -d)"
trap 'rm -rf "$overlay"' EXIT
echo "== colcon build of src/ for ROS 2 Jazzy ($(python3 --version))"
env -u PYTHONDONTWRITEBYTECODE colcon --log-base "$overlay/log" build --base-paths "$root/src" --build-base "$overlay/build" \
  --install-base "$overlay/install" --event-handlers console_cohesion- summary+ 2>&1 | tail -n 3
source "$overlay/install/setup.bash"
set -u
cd "$root"
# pytest 8 or newer with launch_testing's plugin installed fails at start-up unless that plugin
# is disabled; Debian's pytest 7 needs it enabled (launch_testing_ros extends it).
plugin_flags=()
if python3 -c 'import sys, pytest; sys.exit(0 if int(pytest.__version__.split(".")[0]) >= 8 else 1)'; then
  plugin_flags=(-p no:launch_testing -p no:launch_testing_ros)
fi
echo "== pytest (ROS 2: rclpy nodes, launchers, live bags)"
python3 -m pytest "${plugin_flags[@]}" -p no:cacheprovider test/test_ros_nodes.py test/test_ros_graph.py "$@"
