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
[ "$rc" -eq 0 ] || exit "$rc"

# The wheel a user installs: built, installed into a venv of its own (its
# dependencies from PyPI), and used as the README shows, outside the source tree.
dist="$here/../target/wheels"
rm -rf "$dist"
(cd "$here" && maturin build --release --strip --quiet --out "$dist")
wheel_venv="$here/../target/wheel-venv"
rm -rf "$wheel_venv"
python3 -m venv "$wheel_venv"
"$wheel_venv/bin/python" -m pip install --quiet --disable-pip-version-check "$dist"/maasa_env-*.whl
(cd "$(mktemp -d)" && "$wheel_venv/bin/python" - <<'PY'
import maasa_env, maasa_env.network as network
mvp = maasa_env.evaluate("a", "mvp", episodes=5)
assert mvp["mean_score"] == 50.0 and mvp["aircraft_lost"] == 0, mvp
assert maasa_env.__file__.find("site-packages") > 0, maasa_env.__file__
assert len(network.program("maasa")["steps"]) == 10
print("the wheel installs and evaluates:", maasa_env.__file__)
PY
)
