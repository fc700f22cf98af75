#!/usr/bin/env bash
# The tests, from a fresh clone: set up .venv with the test dependencies, lint, prove the
# packages build with colcon, then run every test; where ROS 2 Jazzy is installed
# (/opt/ros/jazzy), also the ROS tests against a colcon overlay (scripts/test_ros.sh).
#   scripts/test.sh [pytest options]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source scripts/bootstrap.sh
bootstrap_venv requirements-test.txt

echo "== ruff"
ruff check src test scripts
echo "== lint-imports (the layers of .importlinter: packages, the bringup's floors, each node's core <- logic <- adapters)"
lint-imports --no-cache --no-logo | sed -n '/^Contracts:/p;/Broken contracts/,$p'
echo "== colcon list / colcon build (ament_python packages, no ROS needed to build)"
colcon list
build="$(mktemp -d)"
trap 'rm -rf "$build"' EXIT
env -u PYTHONDONTWRITEBYTECODE colcon --log-base "$build/log" build --base-paths src --build-base "$build/build" --install-base "$build/install" \
  --event-handlers console_cohesion- summary+ 2>&1 | tail -n 3
for pkg in tractor_dynamics tractor_path_planner tractor_fuzzy_pid tractor_driver tractor_sil; do
  ls "$build/install/$pkg/lib/$pkg/" >/dev/null || { echo "colcon build did not install $pkg's executables" >&2; exit 1; }
done
echo "== pytest"
python -m pytest "$@"
if [[ -f /opt/ros/jazzy/setup.bash ]]; then
  bash scripts/test_ros.sh
else
  echo "== ROS 2 tests: skipped, no ROS 2 Jazzy at /opt/ros/jazzy (the tests above skipped theirs with the reason)"
fi
