#!/usr/bin/env bash
# Create or refresh a local virtual environment from pinned requirements.
#
#   tools/bootstrap.sh [main|jazzy]
#
# main  -> .venv        (requirements/main.txt: everything, the workspace packages editable)
# jazzy -> .venv-jazzy  (requirements/jazzy.txt: ROS 2 Jazzy's numpy/scipy, for test/core)
#
# An environment, once built, is identified by its own interpreter (what its bin/python
# runs), the requirements file and this script: their hash is kept in
# <venv>/.bootstrap-hash, with a second hash of the workspace packages'
# setup.py/setup.cfg/package.xml. Which python3 PATH finds first (an activated
# environment, pyenv, a new system Python) does not matter; it is rebuilt only when the
# requirements or this script change, when its interpreter no longer runs, or when
# PYTHON names another interpreter. PYTHON=/path/to/python3.11 chooses the interpreter of a
# new build (3.11 or newer; default: the first of python3, python3.13, python3.12,
# python3.11 on PATH, python3.12 first for jazzy), never a virtual environment's own.
#
# A new build is made in <venv>.tmp-<pid>, its paths rewritten to <venv>, and moved into
# place only when complete: an interrupted or failed build (Ctrl-C, kill, timeout, a pip
# error) leaves the previous environment as it was and says so in one line; a later run
# removes a build directory whose process is gone.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
script="$root/tools/bootstrap.sh"
flavour=${1:-main}
case "$flavour" in
  main)  venv="$root/.venv";       req="$root/requirements/main.txt"; prefer="" ;;
  # Jazzy's Ubuntu 24.04 runs Python 3.12: a new jazzy build prefers it where installed.
  jazzy) venv="$root/.venv-jazzy"; req="$root/requirements/jazzy.txt"; prefer="python3.12" ;;
  *) echo "bootstrap: unknown environment '$flavour' (expected main or jazzy)" >&2; exit 2 ;;
esac
name=${venv#"$root"/}
tmp="$venv.tmp-$$"
old="$venv.old-$$"
log=""
child=""

# Report of the interpreter a python runs (resolving venvs and shims): version, then path.
interpreter_id='import os, sys
base = getattr(sys, "_base_executable", None) or sys.executable
print(sys.version.replace("\n", " "))
print(os.path.realpath(base))'

# Rewrite the build directory's path to the final one in every text file of an
# environment but site-packages (console scripts' shebangs, activate files, pyvenv.cfg).
relocate='import os, sys
src, dst = os.fsencode(sys.argv[1]), os.fsencode(sys.argv[2])
for top, dirs, files in os.walk(src):
    dirs[:] = [d for d in dirs if d != b"site-packages"]
    for f in files:
        path = os.path.join(top, f)
        if os.path.islink(path):
            continue
        with open(path, "rb") as fh:
            data = fh.read()
        if src in data and b"\0" not in data:
            with open(path, "wb") as fh:
                fh.write(data.replace(src, dst))'

cleanup() {
  rm -rf "$tmp" "$old"
  [ -z "$log" ] || rm -f "$log"
}

on_signal() {  # $1: INT or TERM
  trap - INT TERM
  if [ -n "$child" ]; then  # the build step runs in its own process group
    kill -TERM -- "-$child" 2>/dev/null || kill -TERM "$child" 2>/dev/null || true
    wait "$child" 2>/dev/null || true
  fi
  cleanup
  echo "bootstrap: interrupted; $name left as it was" >&2
  if [ "$1" = INT ]; then exit 130; else exit 143; fi
}
trap cleanup EXIT
trap 'on_signal INT' INT
trap 'on_signal TERM' TERM

# Run "$@" as a child in its own process group, its output into $log; on failure print
# the end of that output and stop. A signal to this script ends the child (on_signal).
step() {
  local what=$1; shift
  if command -v setsid >/dev/null 2>&1; then
    setsid "$@" >"$log" 2>&1 &
  else
    "$@" >"$log" 2>&1 &
  fi
  child=$!
  local rc=0
  wait "$child" || rc=$?
  child=""
  if [ "$rc" -ne 0 ]; then
    tail -n 15 "$log" >&2
    echo "bootstrap: $what failed (exit code $rc); $name left as it was" >&2
    exit 1
  fi
}

find_python() {  # prints the base interpreter for a new build
  local c base
  for c in ${PYTHON:-} $prefer python3 python3.13 python3.12 python3.11; do
    command -v "$c" >/dev/null 2>&1 || continue
    if base=$("$c" -c "import sys
sys.exit(0 if sys.version_info >= (3, 11) else 1)" 2>/dev/null &&
              "$c" -c "$interpreter_id" 2>/dev/null | sed -n 2p) && [ -n "$base" ]; then
      echo "$base"; return 0
    fi
    if [ -n "${PYTHON:-}" ] && [ "$c" = "$PYTHON" ]; then
      echo "bootstrap: PYTHON=$PYTHON is not a Python 3.11 or newer" >&2
      return 1
    fi
  done
  echo "bootstrap: no Python 3.11+ found (set PYTHON=/path/to/python3.11)" >&2
  return 1
}

req_hash_for() {  # $1: the environment's interpreter version line
  (cat "$req" "$script"; echo "$1") | sha256sum | cut -d' ' -f1
}

# A stale build directory of a bootstrap that is gone (killed before it could clean up).
for d in "$venv".tmp-* "$venv".old-*; do
  [ -d "$d" ] || continue
  pid=${d##*-}
  case "$pid" in *[!0-9]*|"") continue ;; esac
  kill -0 "$pid" 2>/dev/null || rm -rf "$d"
done

packages=()
for d in "$root"/src/*/; do
  [ -f "$d/setup.py" ] && packages+=("${d%/}")
done
pkg_hash=$(cat "${packages[@]/%//setup.py}" "${packages[@]/%//setup.cfg}" \
               "${packages[@]/%//package.xml}" | sha256sum | cut -d' ' -f1)

# What the existing environment is, from its own interpreter.
reason=""
if [ ! -f "$venv/.bootstrap-hash" ]; then
  reason="no complete environment yet"
elif ! have=$("$venv/bin/python" -c "$interpreter_id" 2>/dev/null); then
  reason="its interpreter no longer runs"
else
  read -r stored_req stored_pkg < "$venv/.bootstrap-hash" || true
  if [ "${stored_req:-}" != "$(req_hash_for "$(sed -n 1p <<<"$have")")" ]; then
    reason="${req#"$root"/} or tools/bootstrap.sh changed"
  elif [ -n "${PYTHON:-}" ]; then
    wanted=$(find_python)
    if [ "$wanted" != "$(sed -n 2p <<<"$have")" ]; then
      reason="PYTHON=$PYTHON is another interpreter than its $(sed -n 2p <<<"$have")"
    fi
  fi
  if [ -z "$reason" ] && [ "${stored_pkg:-}" = "$pkg_hash" ]; then
    exit 0
  fi
fi

install_packages() {  # $1: environment directory
  local env=$1 p n s editable=()
  for p in "${packages[@]}"; do editable+=(-e "$p"); done
  step "pip install of the workspace packages" "$env/bin/python" -m pip install --quiet \
    --disable-pip-version-check --no-deps --no-build-isolation "${editable[@]}"
  # ament_python's setup.cfg sends console scripts to lib/<package>/ (where `ros2 run`
  # looks); link them into the environment's bin/ so they are on PATH once activated.
  for p in "${packages[@]}"; do
    n=$(basename "$p")
    [ -d "$env/lib/$n" ] || continue
    for s in "$env/lib/$n"/*; do
      ln -sf "../lib/$n/$(basename "$s")" "$env/bin/$(basename "$s")"
    done
  done
}

log=$(mktemp "${TMPDIR:-/tmp}/bootstrap.XXXXXX")
if [ -n "$reason" ]; then
  py=$(find_python)
  version=$("$py" -c "$interpreter_id" | sed -n 1p)
  echo "bootstrap: building $name with Python ${version%% *} ($py) from ${req#"$root"/}:" \
       "$reason" >&2
  step "python -m venv" "$py" -m venv --prompt "$(basename "$venv")" "$tmp"
  touch "$tmp/COLCON_IGNORE"          # keep colcon from crawling into the environment
  step "pip install -r ${req#"$root"/}" "$tmp/bin/python" -m pip install --quiet \
    --disable-pip-version-check -r "$req"
  install_packages "$tmp"
  # Scripts, activate files and pyvenv.cfg name the build directory: name the final one.
  step "moving the paths of $tmp to $venv" "$tmp/bin/python" -c "$relocate" "$tmp" "$venv"
  echo "$(req_hash_for "$version") $pkg_hash" > "$tmp/.bootstrap-hash"
  if [ -e "$venv" ] || [ -L "$venv" ]; then mv "$venv" "$old"; fi
  mv "$tmp" "$venv"
  rm -rf "$old"
else
  echo "bootstrap: workspace packages changed, reinstalling them into $name" >&2
  install_packages "$venv"
  echo "$stored_req $pkg_hash" > "$venv/.bootstrap-hash"
fi
echo "bootstrap: $name ready" >&2
