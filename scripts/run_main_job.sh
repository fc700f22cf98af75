#!/usr/bin/env bash
# The main job, from a fresh clone: set up .venv, then run the N-shape scenario three ways and
# print them side by side (the paper's controller with the scenario's blends and with feasible
# blends, the improved mode), each recorded with its metrics and plots.
#   scripts/run_main_job.sh                        ->  tractor-sil compare --scenario n_shape
#   scripts/run_main_job.sh [tractor-sil run options]   one run, e.g. --scenario curve --feasible-blends
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
source scripts/bootstrap.sh
bootstrap_venv requirements.txt
if [[ $# -eq 0 ]]; then exec tractor-sil compare --scenario n_shape; fi
exec tractor-sil run "$@"
