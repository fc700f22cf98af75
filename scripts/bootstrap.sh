# Sourced by the other scripts: create .venv (once) and install the project into it.
#   bootstrap_venv requirements.txt|requirements-test.txt
# The venv gets a COLCON_IGNORE so that `colcon list/build` at the repo root never sees it.
bootstrap_venv() {
  local requirements="$1"
  local root; root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  local python="${PYTHON:-python3}"
  "$python" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 10) else 1)' \
    || { echo "tractor SIL needs Python >= 3.10 ($python is $("$python" --version 2>&1))" >&2; return 2; }
  VENV="$root/.venv"
  if [[ ! -x "$VENV/bin/python" ]]; then
    "$python" -m venv "$VENV"
  fi
  touch "$VENV/COLCON_IGNORE"
  local stamp="$VENV/.installed-$(basename "$requirements")"
  # requirements-test.txt includes requirements.txt: a change to either reinstalls
  if [[ ! -f "$stamp" || "$root/$requirements" -nt "$stamp" || "$root/requirements.txt" -nt "$stamp" \
        || -n "${TRACTOR_SIL_REINSTALL:-}" ]]; then
    echo "setting up $VENV ($requirements)..." >&2
    local log="$VENV/pip-install.log"
    {
      "$VENV/bin/python" -m pip install --upgrade pip &&
      "$VENV/bin/python" -m pip install -r "$root/$requirements" &&
      "$VENV/bin/python" -m pip install --no-deps \
        -e "$root/src/tractor_common" -e "$root/src/tractor_dynamics" -e "$root/src/tractor_path_planner" \
        -e "$root/src/tractor_fuzzy_pid" -e "$root/src/tractor_driver" -e "$root/src/tractor_sil"
    } >"$log" 2>&1 || { tail -n 40 "$log" >&2; echo "pip install failed (full log: $log)" >&2; return 1; }
    touch "$stamp"
  fi
  export PATH="$VENV/bin:$PATH"
}
