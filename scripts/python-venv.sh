#!/usr/bin/env bash
# Creates target/wire-venv, the Python environment of the foreign-controller example
# (controller/examples/python/sc_controller.py) and of its test (tests/tests/python_controller.rs),
# with the pinned requirements. Idempotent and fast when the venv is already up to date: it
# reinstalls only when requirements.txt changed since the last successful install.
#
#   scripts/python-venv.sh            # then: target/wire-venv/bin/python
#   PYTHON=python3.12 scripts/python-venv.sh
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/wire-venv
requirements=controller/examples/python/requirements.txt
stamp=$venv/.requirements.installed
python=${PYTHON:-}
if [ -z "$python" ]; then
  for candidate in python3.11 python3; do
    if command -v "$candidate" >/dev/null; then python=$candidate; break; fi
  done
fi
if [ -z "$python" ]; then
  echo "python-venv.sh: no python3 found (set PYTHON=...)" >&2
  exit 1
fi
# The example reads the scenario with tomllib (Python 3.11).
if ! "$python" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
  echo "python-venv.sh: $python is $("$python" --version 2>&1); the example needs Python 3.11 or newer (set PYTHON=...)" >&2
  exit 1
fi

if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && cmp -s "$stamp" "$requirements" \
  && "$venv/bin/python" -c "import iceoryx2" 2>/dev/null; then
  exit 0
fi

if ! "$python" -m venv --help >/dev/null 2>&1; then
  # Debian's python3 needs the venv module installed separately.
  if command -v apt-get >/dev/null; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    export DEBIAN_FRONTEND=noninteractive
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq python3-venv
  fi
fi
mkdir -p target
"$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$requirements"
cp "$requirements" "$stamp"
echo "python-venv.sh: $venv ready ($("$venv/bin/python" --version), $(grep -v '^#' "$requirements" | tr '\n' ' '))"
