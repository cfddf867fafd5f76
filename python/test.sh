#!/usr/bin/env bash
# The Python binding's tests: a venv (target/python-venv, or $VENV), the
# binding built into it with maturin, then pytest. No tests collected
# (pytest's exit code 5) is a failure.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="${VENV:-$here/../target/python-venv}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  "maturin[patchelf]>=1.16,<2" pytest pettingzoo gymnasium numpy safetensors
# shellcheck disable=SC1091
source "$venv/bin/activate"
(cd "$here" && maturin develop --release --quiet)
set +e
python -m pytest -q "$here/tests"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "pytest collected no tests" >&2
  exit 1
fi
exit "$rc"
