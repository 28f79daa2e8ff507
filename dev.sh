#!/usr/bin/env bash
# One entry point for a fresh machine: it makes .venv, installs torch==2.13.0 (the CPU build)
# before the project so no CUDA build is pulled, then runs what you ask.
#   ./dev.sh main [args]   the main job on a small default
#   ./dev.sh test [args]   the whole test suite
#   ./dev.sh test-lerobot  the LeRobot export's test, in .venv-lerobot (see setup_lerobot)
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

# LeRobot's dataset code imports torchvision, whose PyPI wheels are CUDA builds that do not load
# beside .venv's CPU torch, so the export's test skips there. This venv takes PyPI's own
# torch==2.13.0 (the CUDA build, ~3 GB, runs on a CPU; --isolated skips a machine's local CPU
# wheels), the extra 'lerobot', and needs FFmpeg's shared libraries for torchcodec.
setup_lerobot() {
    local venv=.venv-lerobot
    if ! ldconfig -p | grep -q libavcodec; then
        echo "test-lerobot: torchcodec needs FFmpeg's libraries (Debian: apt-get install ffmpeg)" >&2
        exit 2
    fi
    if [ ! -x "$venv/bin/python" ]; then
        "$PY" -m venv "$venv"
    fi
    local stamp="$venv/.installed" want
    want=$(cat pyproject.toml | sha1sum | cut -c1-12)
    if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
        # The CUDA torch and its nvidia-* wheels unpack to about 6 GB in the venv, with the
        # downloads unpacked under $TMPDIR while pip installs: say so up front, for each of the
        # two places, instead of failing mid-install on a full disk.
        local need_gb=10 free_gb place
        for place in . "${TMPDIR:-/tmp}"; do
            free_gb=$(( $(df --output=avail -k "$place" | tail -1) / 1048576 ))
            if [ "$free_gb" -lt "$need_gb" ]; then
                echo "test-lerobot: installing $venv needs about $need_gb GB free on" \
                    "$(cd "$place" && pwd); $free_gb GB is free (df -h $place): free some space," \
                    "point TMPDIR elsewhere, or keep an installed $venv" >&2
                exit 2
            fi
        done
        local pip=("$venv/bin/python" -m pip --isolated ${PIP_CERT:+--cert "$PIP_CERT"})
        "${pip[@]}" install -q "torch==2.13.0" "torchvision==0.28.0"
        "${pip[@]}" install -q -e ".[test,lerobot]" "torch==2.13.0" "torchvision==0.28.0"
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
    test-lerobot)
        setup_lerobot
        MCENV_REQUIRE_LEROBOT=1 exec .venv-lerobot/bin/python -m pytest tests/test_lerobot_export.py "$@"
        ;;
    lint)
        setup
        "$VENV/bin/ruff" check .
        exec "$VENV/bin/ruff" format --check .
        ;;
    *)
        echo "usage: ./dev.sh main|test|test-lerobot|lint [args]" >&2
        exit 2
        ;;
esac
