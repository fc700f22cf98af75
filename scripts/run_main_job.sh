#!/usr/bin/env bash
# The main job, from a fresh clone: set up .venv, then simulate a scenario, record the bag and
# write metrics and plots.   scripts/run_main_job.sh [tractor-sil run options]
# Default: tractor-sil run --scenario n_shape  ->  runs/n_shape-<time>/{bag/,metrics.json,path.png,errors.png}
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source scripts/bootstrap.sh
bootstrap_venv requirements.txt
if [[ $# -eq 0 ]]; then set -- --scenario n_shape; fi
exec tractor-sil run "$@"
