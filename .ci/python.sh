#!/usr/bin/env bash
# CI's python stage: build the package's abi3 wheel with maturin (pinned, from pip), install
# that wheel in a fresh venv with the pinned test dependencies, and run python/tests.
#
#   .ci/python.sh --bin target/release/flightschool [--sb3]
#
# --bin: the flightschool binary the tests compare against (`flightschool rollout`, `act`).
# --sb3: also install python/requirements-sb3.txt (Stable-Baselines3 and torch, about 7 GB and
#        4 minutes here) so python/tests/test_sb3.py runs instead of being skipped.
# The wheel is built in the workspace's release profile and target dir ($CARGO_TARGET_DIR or
# target/), so after `cargo build --release` it compiles only pyo3 and the bindings.
set -euo pipefail
cd "$(dirname "$0")/.."

bin=""
sb3=0
while [ $# -gt 0 ]; do
    case "$1" in
        --bin) bin="$2"; shift 2 ;;
        --sb3) sb3=1; shift ;;
        *) echo "usage: .ci/python.sh --bin PATH [--sb3]" >&2; exit 2 ;;
    esac
done
[ -n "$bin" ] || { echo "usage: .ci/python.sh --bin PATH [--sb3]" >&2; exit 2; }

echo "== python: maturin build --release (abi3 wheel), pip install it, pytest python/tests"
start=$(date +%s)
pyenv=".ci/.venv-python"
if ! python3 -m venv "$pyenv" 2>/dev/null; then
    apt-get update -qq && apt-get install -y -qq --no-install-recommends python3-venv >/dev/null
    python3 -m venv "$pyenv"
fi
pip=("$pyenv/bin/pip" install --quiet --disable-pip-version-check)
"${pip[@]}" -r python/requirements-test.txt
if [ "$sb3" = 1 ]; then
    "${pip[@]}" -r python/requirements-sb3.txt
fi

wheels="$(mktemp -d)"
trap 'rm -rf "$wheels"' EXIT
"$pyenv/bin/maturin" build --release --locked --quiet -m python/Cargo.toml -o "$wheels"
wheel=("$wheels"/flightschool-*.whl)
case "${wheel[0]}" in
    *-cp39-abi3-*.whl) ;;
    *) echo "python: ${wheel[0]##*/} is not an abi3 (cp39-abi3) wheel"; exit 1 ;;
esac
echo "python: built ${wheel[0]##*/}"
"${pip[@]}" --force-reinstall --no-deps "${wheel[0]}"

pytest_rc=0
FLIGHTSCHOOL_BIN="$bin" "$pyenv/bin/python" -m pytest -q -p no:cacheprovider python/tests \
    || pytest_rc=$?
case "$pytest_rc" in
    0) ;;
    5) echo "python tests: pytest collected no tests (python/tests missing?)"; exit 1 ;;
    *) echo "python tests failed (pytest exit code $pytest_rc)"; exit "$pytest_rc" ;;
esac
echo "python: stage took $(( $(date +%s) - start )) s"
