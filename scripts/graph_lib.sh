# shellcheck shell=bash
# What the graph scripts share (sourced, not run): the ros2 / ros2z verbs, the router,
# background nodes in their own process groups, readiness by discovery, and the trap
# that leaves no process behind.
#
# Environment:
#   HELI_PYTHON           interpreter with the workspace installed (default: .venv/bin/python)
#   HELI_ROUTER_ENDPOINT  router endpoint (tcp/HOST:PORT); given, the scripts write their own
#                         session config connecting there; default tcp/localhost:7447 and
#                         ZENOH_SESSION_CONFIG_URI as set
#   HELI_USE_ROS2         1: ros2 run / ros2 node list / ros2 param set; 0: ros2z; default:
#                         1 when `ros2` is on PATH and rclpy imports
#   HELI_WAIT_TIMEOUT     s to wait for a node to appear (default 60)

graph_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PY=${HELI_PYTHON:-$graph_root/.venv/bin/python}
WAIT_TIMEOUT=${HELI_WAIT_TIMEOUT:-60}
if [ -z "${HELI_USE_ROS2:-}" ]; then
  if command -v ros2 >/dev/null 2>&1 && python3 -c 'import rclpy' >/dev/null 2>&1; then
    HELI_USE_ROS2=1
  else
    HELI_USE_ROS2=0
  fi
fi
set -m  # every background job in its own process group: a signal reaches all of a node

PIDS=()    # background processes, each its own group
NAMES=()   # their names, for messages
LOGS=()    # their log files
ROUTER_PID=""
# bash runs a pending trap as soon as `cmd &` returns, before the line that records $!:
# a signal that arrives during the fork would leave that process unrecorded. So every
# fork sets FORKING to $! from before it and clears it once $! is recorded; stop_all
# adopts a $! that differs from FORKING (forked, not yet recorded).
FORKING=""

say() { echo "$PROG: $*" >&2; }
free_port() { "$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
die() { say "error: $*"; exit 1; }

# --- one function per verb: ros2 where ROS 2 is installed, ros2z otherwise -----------
ros_run() {  # PACKAGE EXECUTABLE ARGS...
  if [ "$HELI_USE_ROS2" = 1 ]; then ros2 run "$@"; else "$PY" -m node_runtime.cli run "$@"; fi
}
ros_node_list() {
  if [ "$HELI_USE_ROS2" = 1 ]; then ros2 node list; else "$PY" -m node_runtime.cli --timeout 1 node list; fi
}
ros_param_set() {  # NODE NAME VALUE (ros2z: the node's service may take a loaded machine
  # more than the default 3 s to discover)
  if [ "$HELI_USE_ROS2" = 1 ]; then ros2 param set "$@"; else "$PY" -m node_runtime.cli --timeout 10 param set "$@"; fi
}
ros_clock_sec() {  # the whole seconds of the sim time on clock (one message)
  local out
  if [ "$HELI_USE_ROS2" = 1 ]; then
    out=$(timeout 5 ros2 topic echo --once --qos-reliability best_effort /clock rosgraph_msgs/msg/Clock)
  else
    out=$(timeout 5 "$PY" -m node_runtime.cli topic echo --once --qos-reliability best_effort /clock rosgraph_msgs/msg/Clock)
  fi
  awk '$1 == "sec:" { print $2; exit }' <<<"$out"
}
ros_record() {  # BAG PARAMS_FILE: the recorder node (it writes run.yaml from the graph)
  ros_run experiments recorder_node --ros-args --params-file "$2" -p "output:=$1"
}

# --- the router -------------------------------------------------------------------
# ensure_router WORKDIR: connect to HELI_ROUTER_ENDPOINT (or tcp/localhost:7447); start
# zenoh_router there if nothing answers.
ensure_router() {
  mkdir -p "$1"
  local endpoint=${HELI_ROUTER_ENDPOINT:-tcp/localhost:7447}
  local hostport=${endpoint#tcp/}
  local host=${hostport%:*} port=${hostport##*:}
  if [ -n "${HELI_ROUTER_ENDPOINT:-}" ]; then
    export ZENOH_SESSION_CONFIG_URI="$1/session.json5"
    "$PY" -c 'import sys; from node_runtime.embedded.session import write_session_config_file as w; w(sys.argv[1], [sys.argv[2]], listen=["tcp/127.0.0.1:0"])' \
      "$ZENOH_SESSION_CONFIG_URI" "$endpoint"
  fi
  if [ "$HELI_USE_ROS2" = 1 ] || (exec 3<>"/dev/tcp/$host/$port") 2>/dev/null; then
    return 0
  fi
  say "no router answers on $endpoint: starting zenoh_router"
  FORKING=${!:-none}
  "$PY" -m node_runtime.router --listen "$endpoint" >"$1/zenoh_router.log" 2>&1 &
  ROUTER_PID=$!
  FORKING=""
  local deadline=$((SECONDS + WAIT_TIMEOUT))
  until grep -q "zenoh_router: ready" "$1/zenoh_router.log" 2>/dev/null; do
    kill -0 "$ROUTER_PID" 2>/dev/null || { tail -n 20 "$1/zenoh_router.log" >&2; die "zenoh_router exited"; }
    [ "$SECONDS" -lt "$deadline" ] || die "zenoh_router not ready within ${WAIT_TIMEOUT} s"
    sleep 0.1
  done
}

# --- background nodes ----------------------------------------------------------------
# start NAME LOG CMD...: CMD in the background, its own process group, output to LOG (-:
# the script's own stdout and stderr).
start() {
  local name=$1 log=$2
  shift 2
  FORKING=${!:-none}
  if [ "$log" = - ]; then "$@" </dev/null & else "$@" </dev/null >"$log" 2>&1 & fi
  PIDS+=("$!")
  NAMES+=("$name")
  LOGS+=("$log")
  FORKING=""
}

# adopt_forked: record the process of a fork interrupted before its $! was recorded.
adopt_forked() {
  if [ -n "$FORKING" ] && [ "${!:-none}" != "$FORKING" ]; then PIDS+=("$!"); fi
  FORKING=""
}

# fail_if_dead [PID]: exit 1 with the last log lines of a node that has exited (PID, a
# process expected to end, excepted).
fail_if_dead() {
  local i status
  for i in "${!PIDS[@]}"; do
    [ "${PIDS[$i]}" != "${1:-}" ] || continue
    if ! kill -0 "${PIDS[$i]}" 2>/dev/null; then
      status=0
      wait "${PIDS[$i]}" || status=$?
      if [ "${LOGS[$i]}" = - ]; then
        say "${NAMES[$i]} exited (status $status)"
      else
        say "${NAMES[$i]} exited (status $status); its last lines (${LOGS[$i]}):"
        tail -n 15 "${LOGS[$i]}" >&2
      fi
      unset "PIDS[$i]"
      exit 1
    fi
  done
}

# finish PID: wait for the started process PID to end, failing early when another one
# exits; then forget it (stop_all no longer signals it). Sets FINISH_STATUS.
finish() {
  local i
  while kill -0 "$1" 2>/dev/null; do
    fail_if_dead "$1"
    sleep 0.2
  done
  FINISH_STATUS=0
  wait "$1" || FINISH_STATUS=$?
  for i in "${!PIDS[@]}"; do
    if [ "${PIDS[$i]}" = "$1" ]; then unset "PIDS[$i]" "NAMES[$i]" "LOGS[$i]"; fi
  done
}

# wait_node NODE...: until every NODE (/name) is in the node list (discovery; one listing
# per round), failing early when a started node exits; at most WAIT_TIMEOUT s.
wait_node() {
  local deadline=$((SECONDS + WAIT_TIMEOUT)) listed name missing
  while :; do
    listed=$(ros_node_list 2>/dev/null || true)
    missing=""
    for name in "$@"; do
      grep -qx -- "$name" <<<"$listed" || missing="$missing $name"
    done
    [ -n "$missing" ] || return 0
    fail_if_dead
    [ "$SECONDS" -lt "$deadline" ] || die "node(s)$missing did not appear within ${WAIT_TIMEOUT} s"
  done
}

# wait_line LOG REGEX NAME: until a line of LOG matches (a node's own readiness report).
wait_line() {
  local deadline=$((SECONDS + WAIT_TIMEOUT))
  until grep -Eq "$2" "$1" 2>/dev/null; do
    fail_if_dead
    [ "$SECONDS" -lt "$deadline" ] || die "$3: '$2' not logged within ${WAIT_TIMEOUT} s"
    sleep 0.1
  done
}

# reap PID DEADLINE: wait for PID (signalled already) until SECONDS reaches DEADLINE, then
# SIGKILL to what is left of its process group, and collect its status.
reap() {
  while kill -0 "$1" 2>/dev/null && [ "$SECONDS" -lt "$2" ]; do sleep 0.05; done
  kill -KILL -- "-$1" 2>/dev/null || true
  wait "$1" 2>/dev/null || true
}

# stop_all [GRACE]: SIGINT to every started process group, then wait (SIGKILL after GRACE
# s, default 10).
stop_all() {
  local pid deadline
  adopt_forked
  for pid in "${PIDS[@]}"; do kill -INT -- "-$pid" 2>/dev/null || true; done
  deadline=$((SECONDS + ${1:-10}))
  for pid in "${PIDS[@]}"; do reap "$pid" "$deadline"; done
  PIDS=()
  NAMES=()
  LOGS=()
}

# stop_others_then_recorder BAG: SIGINT to every started node but the first (the
# recorder), then wait until the recorder's bag stops growing (it writes what it holds
# every flush_interval = 0.5 s; unchanged over 1.5 s: it has taken everything sent), at
# most 30 s, then SIGINT to the recorder too.
stop_others_then_recorder() {
  local i pid size last="" same=0 deadline
  for i in "${!PIDS[@]}"; do
    [ "$i" = 0 ] || kill -INT -- "-${PIDS[$i]}" 2>/dev/null || true
  done
  for i in "${!PIDS[@]}"; do
    [ "$i" = 0 ] && continue
    pid=${PIDS[$i]}
    deadline=$((SECONDS + 10))
    while kill -0 "$pid" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do sleep 0.05; done
  done
  deadline=$((SECONDS + 30))
  while [ "$same" -lt 3 ] && [ "$SECONDS" -lt "$deadline" ]; do
    sleep 0.5
    size=$(cat "$1"/*.mcap 2>/dev/null | wc -c)
    if [ "$size" = "$last" ]; then same=$((same + 1)); else same=0; last=$size; fi
  done
  stop_all
}

# stop_router [GRACE]: SIGTERM to the router started here, SIGKILL after GRACE s (10).
stop_router() {
  if [ -n "$ROUTER_PID" ]; then
    kill -TERM -- "-$ROUTER_PID" 2>/dev/null || true
    reap "$ROUTER_PID" $((SECONDS + ${1:-10}))
    ROUTER_PID=""
  fi
}

# The exit trap stops every node (SIGINT, then SIGKILL to what is left after 10 s), then the
# router, then runs the script's own at_exit if it defines one. A second Ctrl-C or
# SIGTERM during that stop sends SIGINT again (a nested script escalates in turn) and
# kills what is left after 3 s, instead of ending the script and orphaning its nodes.
run_at_exit() { if declare -F at_exit >/dev/null; then at_exit; fi; }
on_exit() {
  local status=$?
  trap - EXIT
  trap on_signal_again INT TERM
  stop_all
  stop_router
  run_at_exit
  exit "$status"
}
on_signal() { say "interrupted: stopping every node"; exit 130; }
on_signal_again() {
  trap '' INT TERM
  say "interrupted again: stopping every node within 3 s"
  stop_all 3
  stop_router 3
  run_at_exit
  exit 130
}
trap on_exit EXIT
trap on_signal INT TERM
