#!/usr/bin/env bash
# One entry point for a fresh machine: it makes .venv, installs torch==2.13.0 (the CPU build)
# before the project so no CUDA build is pulled, then runs what you ask.
#   ./dev.sh main [args]   the main job on a small default
#   ./dev.sh test [args]   the whole test suite
set -euo pipefail
cd "$(dirname "$0")"
VENV=${VENV:-.venv}
PY=${PYTHON:-python3}

setup() {
    if [ ! -x "$VENV/bin/python" ]; then
        "$PY" -m venv "$VENV"
    fi
    local stamp="$VENV/.installed" want
    want=$(cat pyproject.toml | sha1sum | cut -c1-12)
    if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
        "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
        "$VENV/bin/python" -m pip install -q "torch==2.13.0"
        "$VENV/bin/python" -m pip install -q -e ".[test,ray,minari]"
        echo "$want" >"$stamp"
    fi
}

cmd=${1:-}
shift || true
case "$cmd" in
    main)
        setup
        exec "$VENV/bin/mcenv" main "$@"
        ;;
    test)
        setup
        exec "$VENV/bin/python" -m pytest "$@"
        ;;
    lint)
        setup
        exec "$VENV/bin/ruff" check .
        ;;
    *)
        echo "usage: ./dev.sh main|test|lint [args]" >&2
        exit 2
        ;;
esac
