# Sourced by the quick-start scripts: make sure .venv exists and matches requirements.txt,
# then put it first on PATH. Needs only python3.11 (or $PYTHON) on a fresh machine.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO/.venv"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
stamp_want="$(cat "$REPO/requirements.txt" "$REPO/src/eps_sim/setup.py" | sha256sum | cut -c1-16)"
stamp_have="$(cat "$VENV/.eps_sim_stamp" 2>/dev/null || true)"
if [ ! -x "$VENV/bin/python" ] || [ "$stamp_want" != "$stamp_have" ]; then
  echo "[eps_sim] setting up $VENV from requirements.txt (first run only) ..." >&2
  [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
  # a pip that does PEP 660 editable installs (console scripts in .venv/bin; Python 3.11's own pip 23.2
  # would fall back to `setup.py develop`, which puts them where colcon wants them: lib/eps_sim)
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "$(grep "^pip==" "$REPO/requirements.txt")" >&2
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$REPO/requirements.txt" >&2
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
      -e "$REPO/src/eps_sim" >&2
  echo "$stamp_want" > "$VENV/.eps_sim_stamp"
fi
export PATH="$VENV/bin:$PATH"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MPLBACKEND="${MPLBACKEND:-Agg}"
cd "$REPO"
