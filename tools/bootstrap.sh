#!/usr/bin/env bash
# Create or refresh a local virtual environment from pinned requirements.
#
#   tools/bootstrap.sh [main|jazzy]
#
# main  -> .venv        (requirements/main.txt: everything, the workspace packages editable)
# jazzy -> .venv-jazzy  (requirements/jazzy.txt: ROS 2 Jazzy's numpy/scipy, for test/core)
#
# The environment is rebuilt only when its inputs change (requirements file, the
# packages' setup.py/setup.cfg/package.xml, this script): their hash is kept in
# <venv>/.bootstrap-hash. Set PYTHON to choose the interpreter (3.11 or newer).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
flavour=${1:-main}
# Jazzy's Ubuntu 24.04 runs Python 3.12: the jazzy set prefers it where it is installed.
case "$flavour" in
  main)  venv="$root/.venv";       req="$root/requirements/main.txt"; prefer="" ;;
  jazzy) venv="$root/.venv-jazzy"; req="$root/requirements/jazzy.txt"; prefer="python3.12" ;;
  *) echo "bootstrap: unknown environment '$flavour' (expected main or jazzy)" >&2; exit 2 ;;
esac

find_python() {
  local c
  for c in ${PYTHON:-} $prefer python3 python3.13 python3.12 python3.11; do
    if command -v "$c" >/dev/null 2>&1 &&
       "$c" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null; then
      echo "$c"; return 0
    fi
  done
  echo "bootstrap: no Python 3.11+ found (set PYTHON=/path/to/python3.11)" >&2
  return 1
}

packages=()
for d in "$root"/src/*/; do
  [ -f "$d/setup.py" ] && packages+=("${d%/}")
done

py=$(find_python)
req_hash=$( (cat "$req" "${BASH_SOURCE[0]}"; command -v "$py"; "$py" --version) | sha256sum | cut -d' ' -f1)
pkg_hash=$(cat "${packages[@]/%//setup.py}" "${packages[@]/%//setup.cfg}" \
               "${packages[@]/%//package.xml}" | sha256sum | cut -d' ' -f1)
if [ -f "$venv/.bootstrap-hash" ] && [ "$(cat "$venv/.bootstrap-hash")" = "$req_hash $pkg_hash" ]; then
  exit 0
fi

if [ ! -f "$venv/.bootstrap-hash" ] || [ "$(cut -d' ' -f1 "$venv/.bootstrap-hash")" != "$req_hash" ]; then
  echo "bootstrap: preparing $venv with $("$py" --version) from ${req#"$root"/}" >&2
  rm -rf "$venv"
  "$py" -m venv "$venv"
  touch "$venv/COLCON_IGNORE"          # keep colcon from crawling into the environment
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
else
  echo "bootstrap: workspace packages changed, reinstalling them into $venv" >&2
fi
editable=()
for p in "${packages[@]}"; do editable+=(-e "$p"); done
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  --no-deps --no-build-isolation "${editable[@]}"
# ament_python's setup.cfg sends console scripts to lib/<package>/ (where `ros2 run`
# looks); link them into the environment's bin/ so they are on PATH once activated.
for p in "${packages[@]}"; do
  name=$(basename "$p")
  if [ -d "$venv/lib/$name" ]; then
    for script in "$venv/lib/$name"/*; do
      ln -sf "../lib/$name/$(basename "$script")" "$venv/bin/$(basename "$script")"
    done
  fi
done
echo "$req_hash $pkg_hash" > "$venv/.bootstrap-hash"
echo "bootstrap: $venv ready" >&2
