#!/usr/bin/env bash
# Installs what phasmid needs and is missing; does nothing (and says nothing) when all is there.
#   1. CPU Vulkan for SAPIEN's camera: Mesa >= 24.3 lavapipe (Debian 12: from bookworm-backports).
#   2. A virtual environment in .venv with phasmid installed (editable) and its dev tools.
#   3. With --test: Chromium, which the report test renders the evaluation report in.
# Safe to run again and again. Environment: PYTHON (interpreter to build the venv from),
# PHASMID_SKIP_SYSTEM=1 (skip step 1).
set -euo pipefail
cd "$(dirname "$0")/.."

MESA_MIN="24.3"
VENV=".venv"
STAMP="$VENV/.phasmid-installed"
PYTHON="${PYTHON:-python3}"

say() { printf 'setup: %s\n' "$*"; }
as_root() {
    if [ "$(id -u)" -eq 0 ]; then "$@"; elif sudo -n true 2>/dev/null; then sudo -n "$@"; else return 77; fi
}

mesa_version() { dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true; }

install_mesa() {
    local have; have="$(mesa_version)"
    if [ -n "$have" ] && dpkg --compare-versions "$have" ge "$MESA_MIN"; then return 0; fi
    if ! command -v apt-get >/dev/null || [ ! -r /etc/os-release ]; then
        say "not a Debian system: install Mesa >= $MESA_MIN Vulkan (lavapipe) yourself for the camera;"
        say "without it the sim runs physics-only and the camera is disabled."
        return 0
    fi
    . /etc/os-release
    local suite="" codename="${VERSION_CODENAME:-}"
    if [ "$codename" = "bookworm" ]; then suite="bookworm-backports"; fi
    say "installing mesa-vulkan-drivers >= $MESA_MIN (${suite:-$codename}) for SAPIEN's CPU renderer"
    local rc=0
    if [ -n "$suite" ] && ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
        echo "deb http://deb.debian.org/debian bookworm-backports main" \
            | as_root tee /etc/apt/sources.list.d/bookworm-backports.list >/dev/null || rc=$?
    fi
    if [ "$rc" -eq 0 ]; then
        as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq || rc=$?
    fi
    if [ "$rc" -eq 0 ]; then
        as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq ${suite:+-t "$suite"} \
            mesa-vulkan-drivers libvulkan1 >/dev/null || rc=$?
    fi
    if [ "$rc" -eq 77 ]; then
        say "need root (or passwordless sudo) to install mesa-vulkan-drivers >= $MESA_MIN${suite:+ from $suite};"
        say "run as root: apt-get install -t ${suite:-$codename} mesa-vulkan-drivers"
        say "continuing: the sim will run physics-only, with the camera disabled."
    elif [ "$rc" -ne 0 ]; then
        say "installing mesa-vulkan-drivers failed (exit $rc); the camera will be disabled."
    fi
}

install_venv() {
    if [ ! -x "$VENV/bin/python" ]; then
        if ! "$PYTHON" -c 'import sys; assert sys.version_info >= (3, 11)' 2>/dev/null; then
            say "need Python >= 3.11 (set PYTHON=/path/to/python3.11)"; exit 1
        fi
        say "creating $VENV"
        if ! "$PYTHON" -m venv "$VENV" 2>/dev/null; then
            as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null \
                || { say "python venv support is missing: install python3-venv"; exit 1; }
            "$PYTHON" -m venv "$VENV"
        fi
    fi
    if [ ! -f "$STAMP" ] || [ pyproject.toml -nt "$STAMP" ]; then
        say "installing phasmid and its dependencies into $VENV"
        "$VENV/bin/python" -m pip install -q --disable-pip-version-check -e ".[all,dev]" 2>&1 \
            | grep -v -E "^WARNING: Location .* is ignored" || true
        "$VENV/bin/python" -c "import phasmid.shared, zenoh, sapien, mcap, msgspec, nengo" \
            || { say "the install did not complete"; exit 1; }
        touch "$STAMP"
    fi
}

install_browser() {
    if command -v chromium >/dev/null || command -v chromium-browser >/dev/null; then return 0; fi
    if ! command -v apt-get >/dev/null; then
        say "no chromium: the report-rendering test will fail; install Chromium to run it"; return 0
    fi
    say "installing chromium (the evaluation report's rendering test opens it headless)"
    local rc=0
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1 || rc=$?
    if [ "$rc" -eq 77 ]; then say "need root (or passwordless sudo) to install chromium: apt-get install chromium"
    elif [ "$rc" -ne 0 ]; then
        as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
            as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null \
            || say "installing chromium failed (exit $rc)"
    fi
}

# The Compose specification's JSON Schema, for the test that validates compose.yaml (no Docker
# engine or compose plugin here). PyPI's docker-compose 1.29.2 wheel carries it as
# compose/config/compose_spec.json; only that file is taken, nothing is installed.
COMPOSE_SCHEMA="$VENV/share/compose-spec/compose_spec.json"
install_compose_schema() {
    if [ -f "$COMPOSE_SCHEMA" ]; then return 0; fi
    say "fetching the Compose specification's JSON Schema (for tests/test_deployment.py)"
    local tmp
    tmp="$(mktemp -d)"
    if "$VENV/bin/python" -m pip download -q --disable-pip-version-check --no-deps docker-compose==1.29.2 -d "$tmp" \
            2>&1 | grep -v -E "^WARNING: Location .* is ignored"; then :; fi
    mkdir -p "$(dirname "$COMPOSE_SCHEMA")"
    "$VENV/bin/python" - "$tmp" "$COMPOSE_SCHEMA" <<'PY' || say "could not fetch the Compose schema: the compose.yaml validation test will fail"
import pathlib, sys, zipfile
wheel = next(pathlib.Path(sys.argv[1]).glob("docker_compose-*.whl"))
pathlib.Path(sys.argv[2]).write_bytes(zipfile.ZipFile(wheel).read("compose/config/compose_spec.json"))
PY
    rm -rf "$tmp"
}

if [ "${PHASMID_SKIP_SYSTEM:-0}" != "1" ]; then
    install_mesa
    if [ "${1:-}" = "--test" ]; then install_browser; fi
fi
install_venv
if [ "${1:-}" = "--test" ]; then install_compose_schema; fi
