#!/usr/bin/env bash
# Make (or reuse) the virtual environment for one Blender version: bash scripts/bootstrap.sh 5.0
# Idempotent: a stamp holding the requirements' checksum skips pip when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
blender="${1:-5.0}"
req="requirements/blender-${blender}.txt"
[ -f "$req" ] || { echo "bootstrap: no $req (supported: $(ls requirements | sed 's/blender-//;s/.txt//' | tr '\n' ' '))" >&2; exit 2; }
venv=".venv-${blender}"
[ "$blender" = "5.0" ] && venv=".venv"

python="$(command -v python3.11 || true)"
if [ -z "$python" ]; then
  python="$(command -v python3 || true)"
  [ -n "$python" ] && "$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || {
    echo "bootstrap: the bpy wheels need Python 3.11 exactly (python3.11 not found)" >&2; exit 2; }
fi

stamp="$venv/.camdodge-stamp"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  [ -x "$venv/bin/python" ] || "$python" -m venv "$venv" \
    || { echo "bootstrap: python3.11 -m venv failed (apt-get install python3.11-venv?)" >&2; exit 2; }
  echo "bootstrap: installing $req into $venv (first run downloads about 400 MB)" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
  echo "$want" > "$stamp"
fi

# The wheel links a few X11/GL libraries even in background mode; install them if missing.
if ! err="$("$venv/bin/python" -c 'import bpy' 2>&1)"; then
  if echo "$err" | grep -q "cannot open shared object file" && command -v apt-get >/dev/null; then
    echo "bootstrap: installing system libraries the bpy wheel needs" >&2
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
      libxrender1 libxxf86vm1 libxfixes3 libxi6 libxkbcommon0 libsm6 libgl1 libegl1 >/dev/null
    "$venv/bin/python" -c 'import bpy'
  else
    echo "$err" >&2; exit 1
  fi
fi
# scripts/bench_instructions.py counts instructions under valgrind (its test runs it).
if ! command -v callgrind_control >/dev/null && command -v apt-get >/dev/null; then
  echo "bootstrap: installing valgrind (scripts/bench_instructions.py)" >&2
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null \
    || echo "bootstrap: valgrind not installed; tests/test_benchmarks.py will say so" >&2
fi
echo "$venv"
