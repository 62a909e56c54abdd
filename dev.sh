#!/usr/bin/env bash
# coop_teleop set-up and entry points. Idempotent: the first call builds .venv
# (Python 3.12, pinned requirements, the packages in editable mode), later
# calls only re-install what changed.
#
#   ./dev.sh demo [coop-teleop run options]   run the main job (headless), results in runs/
#   ./dev.sh test [pytest options] [paths]    run the whole test suite (on 2 pytest-xdist workers), or the named tests
#   ./dev.sh shell                            a shell with the environment set
#   ./dev.sh env                              print the environment lines to eval
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)
VENV=${COOP_TELEOP_VENV:-$ROOT/.venv}
DEMO_SCENARIO=${COOP_TELEOP_DEMO:-transport_base}

die() { echo "dev.sh: $*" >&2; exit 1; }

is312() { [ -x "$1" ] && "$1" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 12) else 1)' 2>/dev/null; }

find_python312() {
    local c
    for c in "${PYTHON312:-}" "$(command -v python3.12 2>/dev/null || true)" /usr/bin/python3.12 /usr/bin/python3 \
             "$(command -v python3 2>/dev/null || true)"; do
        [ -n "$c" ] && is312 "$c" && { echo "$c"; return 0; }
    done
    if command -v pyenv >/dev/null 2>&1; then
        for v in $(pyenv versions --bare 2>/dev/null | grep -E '^3\.12(\.|$)' || true); do
            c="$(pyenv prefix "$v" 2>/dev/null)/bin/python3.12"
            is312 "$c" && { echo "$c"; return 0; }
        done
    fi
    for c in "$HOME"/.pyenv/versions/3.12*/bin/python3.12; do
        is312 "$c" && { echo "$c"; return 0; }
    done
    return 1
}

# pip, quiet; the pip configuration of some machines names local indexes that
# may be absent, and pip warns once per package about each: drop those lines.
pipq() {
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check "$@" 2> >(grep -v 'is ignored: it is neither a file nor a directory' >&2)
}

setup() {
    if ! is312 "$VENV/bin/python"; then
        local py
        py=$(find_python312) || die "no Python 3.12 found (ROS 2 Jazzy's wheels need it). Install it
  (Ubuntu 24.04: apt install python3.12-venv; elsewhere: pyenv install 3.12) or set PYTHON312=/path/to/python3.12"
        echo "dev.sh: creating $VENV with $py" >&2
        rm -rf "$VENV"
        "$py" -m venv "$VENV" || die "could not create a venv with $py (on Debian/Ubuntu: apt install python3.12-venv)"
    fi
    local stamp="$VENV/.coop_teleop_installed" want
    want=$( (cat requirements.txt; find src -name setup.py -o -name package.xml | sort | xargs cat) | sha256sum | cut -d' ' -f1)
    if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
        echo "dev.sh: installing requirements (pybullet builds from source once, a few minutes)" >&2
        pipq -r requirements.txt
        local pkgs=()
        for p in src/*/setup.py; do pkgs+=(-e "$(dirname "$p")"); done
        pipq --no-deps --no-build-isolation "${pkgs[@]}"
        echo "$want" > "$stamp"
    fi
    export VIRTUAL_ENV="$VENV" PATH="$VENV/bin:$PATH" AMENT_PREFIX_PATH="$VENV"
    export COOP_TELEOP_CONFIG="$ROOT/config"
    export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
    export PYTHONUNBUFFERED=1
    # the controllers' numba kernels compile once into their on-disk cache (here rather than in
    # the first run, or in every test worker at once); again only when kernels.py changes
    local kernels=src/coop_teleop_slave/coop_teleop_slave/kernels.py kstamp="$VENV/.coop_teleop_kernels"
    if [ "$(cat "$kstamp" 2>/dev/null)" != "$(sha256sum "$kernels" | cut -d' ' -f1)" ]; then
        echo "dev.sh: compiling the controllers' numba kernels (once, up to a few minutes)" >&2
        python -c 'from coop_teleop_slave.kernels import warm; warm()'
        sha256sum "$kernels" | cut -d' ' -f1 > "$kstamp"
    fi
}

cmd=${1:-}
[ $# -gt 0 ] && shift
case "$cmd" in
    demo)  setup; exec coop-teleop run "$DEMO_SCENARIO" "$@" ;;
    test)  setup
           # the named tests as named, serially: ./dev.sh test test/channel -x
           for a in "$@"; do [[ $a != -* && -e ${a%%::*} ]] && exec python -m pytest "$@"; done
           # the whole suite on pytest-xdist workers, a test file at a time each (a module's shared run
           # is made once); -n N after it sets the number, -n 0 or -p no:xdist runs it serially
           workers=(-n 2 --dist loadfile)
           for a in "$@"; do [[ $a == no:xdist || $a == -pno:xdist ]] && workers=(); done
           exec python -m pytest test "${workers[@]}" "$@" ;;
    shell) setup; exec "${SHELL:-bash}" ;;
    env)   setup; echo "export VIRTUAL_ENV=$VENV PATH=$VENV/bin:\$PATH AMENT_PREFIX_PATH=$VENV COOP_TELEOP_CONFIG=$ROOT/config ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" ;;
    *) echo "usage: ./dev.sh demo|test|shell|env [args]" >&2; exit 2 ;;
esac
