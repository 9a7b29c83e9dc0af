#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
# colcon build and colcon test of this package in a throw-away workspace, as a ROS user would:
#   WS/src/quad_mpc_ros   copy of the checkout (tracked and untracked, not ignored, files)
#   WS/venv               colcon (PyPI: colcon-common-extensions) + requirements*.txt, marked
#                         COLCON_IGNORE so colcon does not crawl it
#   1. colcon build (plain install), colcon test, colcon test-result (fails on any failure)
#   2. colcon build --symlink-install into its own build/install bases; its layout is checked
#   Both: the executables, the ament index marker, package.xml, config and launch installed,
#   and quad-mpc reachable on PATH after sourcing the install (setup.sh).
# Every stage runs even when an earlier one failed; the exit status is 1 if any failed.
# Usage: tools/colcon_check.sh [WS] [PYTHON]   (default build/colcon-ws, python3)
#   COLCON_CHECK_REUSE_VENV=1 keeps an existing WS/venv (faster when iterating)
set -eu
repo=$(cd "$(dirname "$0")/.." && pwd)
ws=${1:-"$repo/build/colcon-ws"}
python=${2:-python3}
pkg=quad_mpc_ros
t0=$(date +%s)
stamp() { echo "colcon_check: $1 ($(( $(date +%s) - t0 )) s)"; }

failed=""
fail() { echo "colcon_check: FAILED: $1" >&2; failed="$failed $1"; }

if [ "${COLCON_CHECK_REUSE_VENV:-0}" = 1 ] && [ -x "$ws/venv/bin/colcon" ]; then
    find "$ws" -mindepth 1 -maxdepth 1 ! -name venv -exec rm -rf {} +
else
    rm -rf "$ws"
fi
mkdir -p "$ws/src/$pkg"
ws=$(cd "$ws" && pwd)
(cd "$repo" && git ls-files -z --cached --others --exclude-standard | xargs -0 tar -cf - --) \
    | tar -xf - -C "$ws/src/$pkg"
if [ ! -x "$ws/venv/bin/colcon" ]; then
    "$python" -m venv "$ws/venv"
    touch "$ws/venv/COLCON_IGNORE"
    "$ws/venv/bin/python" -m pip install -q --upgrade pip
    "$ws/venv/bin/python" -m pip install -q colcon-common-extensions \
        -r "$repo/requirements.txt" -r "$repo/requirements-test.txt"
fi
stamp "workspace and venv ready"

cd "$ws"
# colcon runs setup.py and pytest with the interpreter it runs under: the venv's
PATH="$ws/venv/bin:$PATH"
export PATH
colcon() { "$ws/venv/bin/python" -m colcon "$@"; }

check_install() {  # $1: install base; the layout ROS expects, and the CLI on PATH
    base=$1
    ok=0
    for exe in quad-mpc plant_node mpc_node tuner_node recorder_node replay_node; do
        test -x "$base/$pkg/lib/$pkg/$exe" || { echo "missing $base/$pkg/lib/$pkg/$exe" >&2; ok=1; }
    done
    for f in share/ament_index/resource_index/packages/$pkg share/$pkg/package.xml \
             share/$pkg/config/mpc.yaml share/$pkg/launch/quad_mpc.launch.py; do
        test -e "$base/$pkg/$f" || { echo "missing $base/$pkg/$f" >&2; ok=1; }
    done
    # a user's shell after `. install/setup.sh` (PATH without the venv: quad-mpc must come
    # from the install); colcon's setup.sh needs COLCON_CURRENT_PREFIX when sourced by sh
    version=$(env -i HOME="$HOME" PATH=/usr/bin:/bin sh -c \
        "COLCON_CURRENT_PREFIX='$ws/$base' . '$ws/$base/setup.sh' && quad-mpc --version") || ok=1
    expected="quad-mpc $(sed -n 's:.*<version>\(.*\)</version>.*:\1:p' "$ws/src/$pkg/package.xml")"
    if [ "$version" = "$expected" ]; then
        echo "colcon_check: $base layout complete; on PATH after sourcing it: $version"
    else
        echo "quad-mpc --version after sourcing $base: '$version', expected '$expected'" >&2
        ok=1
    fi
    return $ok
}

if colcon build --build-base build --install-base install; then
    check_install install || fail "install layout"
else
    fail "colcon build"
fi
stamp "colcon build"
# colcon test returns 0 even when tests fail; colcon test-result reports them and fails
colcon test --build-base build --install-base install --event-handlers console_cohesion+ \
    --pytest-args -p no:cacheprovider || fail "colcon test"
stamp "colcon test"
colcon test-result --test-result-base build --verbose > "$ws/test-result.txt" 2>&1 \
    || fail "colcon test-result"
cat "$ws/test-result.txt"
# no result files, or results without tests, is a failure too
grep -qE "^Summary: [1-9][0-9]* tests" "$ws/test-result.txt" || fail "colcon test ran no test"
stamp "colcon test-result"

if colcon build --symlink-install --build-base build-symlink --install-base install-symlink; then
    check_install install-symlink || fail "symlink install layout"
else
    fail "colcon build --symlink-install"
fi
stamp "colcon build --symlink-install"

if [ -n "$failed" ]; then
    echo "colcon_check: failed:$failed" >&2
    exit 1
fi
echo "colcon_check: all stages passed"
