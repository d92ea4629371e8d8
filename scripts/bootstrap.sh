#!/usr/bin/env bash
# One-command set-up for a fresh machine, then the main job or the test suite.
#
#   bash scripts/bootstrap.sh demo   # set up, then render + split + score + benchmark the built-in objects
#   bash scripts/bootstrap.sh test   # set up with the test tools (torch, the grasp extra), then lint, type-check and run the tests
#
# Set-up: a virtual environment in .venv (override with SCDATA_VENV), scdata installed into it
# (editable), and, when run as root on Debian/Ubuntu, the system libraries it can use:
# libusb-1.0-0 (imported by Open3D's wheel) and libosmesa6 (the fastest CPU renderer), and for
# `test` Debian's chromium (the report's browser test; it skips with a message without it). Without
# root nothing system-wide is touched: `--renderer auto` then falls back to EGL or to Open3D's
# ray caster, and says so.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-demo}"
shift || true
VENV="${SCDATA_VENV:-.venv}"
PY="${PYTHON:-python3}"

install_system_packages() {
  local missing=()
  ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || missing+=(libusb-1.0-0)
  ldconfig -p 2>/dev/null | grep -q 'libOSMesa.so' || missing+=(libosmesa6)
  # test set-up only: a headless browser for the report's browser test (it skips without one)
  if [ "${1:-}" = "test" ] && ! command -v chromium >/dev/null 2>&1 \
      && ! command -v chromium-browser >/dev/null 2>&1; then
    missing+=(chromium fonts-dejavu-core)
  fi
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "bootstrap: installing system packages: ${missing[*]}"
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
      --no-install-recommends "${missing[@]}") >/dev/null \
      || echo "bootstrap: could not install ${missing[*]}; continuing (renderers fall back)"
  else
    echo "bootstrap: not root or no apt-get; missing optional system libraries: ${missing[*]}"
  fi
}

setup() {
  local extras="$1"
  install_system_packages "${2:-}"
  if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
  fi
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$VENV/bin/python" -m pip install -q -e ".${extras}"
}

case "$mode" in
  demo)
    setup ""
    exec "$VENV/bin/scdata" demo "$@"
    ;;
  test)
    # grasp: MuJoCo + CoACD (binary wheels from PyPI), so the grasp tests run here too
    setup "[test,distributed,grasp]" test
    # The reference model's tests need torch (the optional extra scdata[model]). torch 2.13.0 is
    # the CPU build on this project's machines; SCDATA_NO_TORCH=1 skips it (those tests skip).
    if [ -z "${SCDATA_NO_TORCH:-}" ] && ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
      "$VENV/bin/python" -m pip install -q "torch==2.13.0" \
        || echo "bootstrap: could not install torch; the model tests will be skipped"
    fi
    # one command a line: under `set -e` a failure inside an `a && b` list does not stop the
    # script (a lint failure used to run on into pytest, whose status CI then reported)
    echo "== pip check"
    "$VENV/bin/python" -m pip check
    # numba compiles each loop at its first call and caches it beside its module: compile them
    # now on the core ruff and mypy leave idle, not in every pytest worker at once (a fresh
    # checkout has no cache; a failure here only means the tests compile them themselves)
    "$VENV/bin/python" scripts/warm_numba.py >"${TMPDIR:-/tmp}/scdata-warm-numba.log" 2>&1 &
    warm_pid=$!
    echo "== ruff"
    "$VENV/bin/ruff" check .
    "$VENV/bin/ruff" format --check .
    echo "== mypy"
    "$VENV/bin/mypy"
    wait "$warm_pid" && cat "${TMPDIR:-/tmp}/scdata-warm-numba.log" \
      || echo "warm_numba.py failed (the tests compile the loops themselves)"
    # one pytest worker per core (pytest-xdist): the suite is CPU-bound and each test owns its
    # temporary folders; work stealing keeps both workers busy to the end (a few tests take
    # a minute); SCDATA_TEST_WORKERS=0 runs it in one process
    echo "== pytest" && exec "$VENV/bin/python" -m pytest -q -p no:cacheprovider \
      -n "${SCDATA_TEST_WORKERS:-auto}" --dist worksteal "$@"
    ;;
  *)
    echo "usage: bash scripts/bootstrap.sh demo|test [args...]" >&2
    exit 2
    ;;
esac
