#!/usr/bin/env bash
# A scenario through the node graph, one process per node, launch-free:
#
#   scripts/run_experiment.sh SCENARIO [--lockstep|--realtime] [--out DIR]
#                             [--controller NAME]... [--no-report] [-p NODE:NAME:=VALUE]...
#
# For each of the scenario's controllers (or those named) in turn: starts the recorder and
# the controller node, then heli_sim_node and scenario_node, in the background (waited for
# by discovery), plays the scenario to its end, stops everything with SIGINT and waits.
# Then the metrics (DIR/metrics.json) and the report (DIR/report.md, DIR/figures/).
# Bags: DIR/bags/<scenario>__<controller>/ with run.yaml; node logs: DIR/logs/<run>/.
# A router is started if none answers (see scripts/graph_lib.sh for the environment).
# `-p NODE:NAME:=VALUE` adds a parameter to a node of every run (NODE: heli_sim, epsac,
# lqr, scenario_node, recorder). Ctrl-C or an error stops every process it started;
# a node that fails makes it exit 1 with that node's last log lines.
set -euo pipefail
PROG=run_experiment.sh
# shellcheck source=scripts/graph_lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/graph_lib.sh"

usage() { sed -n '2,15p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
scenario="" mode=lockstep out="" report=1
controllers=() extra=()
while [ "$#" -gt 0 ]; do
  case "$1" in
    --lockstep) mode=lockstep; shift ;;
    --realtime) mode=realtime; shift ;;
    --out) [ "$#" -ge 2 ] || die "--out needs a directory"; out=$2; shift 2 ;;
    --controller) [ "$#" -ge 2 ] || die "--controller needs a name"; controllers+=("$2"); shift 2 ;;
    --no-report) report=0; shift ;;
    -p) [ "$#" -ge 2 ] || die "-p needs NODE:NAME:=VALUE"; extra+=("$2"); shift 2 ;;
    -h|--help) usage; exit 0 ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) [ -z "$scenario" ] || die "one SCENARIO only (got $scenario and $1)"; scenario=$1; shift ;;
  esac
done
[ -n "$scenario" ] || die "SCENARIO missing (a shipped name or a file; see --help)"
[ -n "$out" ] || out="out/graph/${scenario##*/}"
out=${out%.yaml}
mkdir -p "$out/bags" "$out/logs" "$out/params"
out=$(cd "$out" && pwd)

plan_args=(plan "$scenario" "$out/params" --mode "$mode")
for c in "${controllers[@]+"${controllers[@]}"}"; do plan_args+=(--controller "$c"); done
plan=$("$PY" -m experiments.graph_plan "${plan_args[@]}") || exit 1
ensure_router "$out/logs/router.$$"

# the -p NODE:NAME:=VALUE options of one node, as --ros-args arguments
node_args() {
  local p
  for p in "${extra[@]+"${extra[@]}"}"; do
    case "$p" in "$1":*) printf '%s\n' -p "${p#"$1":}" ;; esac
  done
}

scenario_status=0
while IFS=$'\t' read -r run package node params; do
  bag="$out/bags/$run"
  logs="$out/logs/$run"
  rm -rf "$bag"
  mkdir -p "$logs"
  say "$run: starting recorder_node, $node, heli_sim, scenario_node ($mode)"
  # The recorder and the controller start together: neither publishes before a sample.
  # Both are in the graph before heli_sim starts, so its first sample is recorded and
  # answered. In lockstep, scenario_node starts with heli_sim: the simulator waits for
  # disturbance(0), and scenario_node sends the samples again to a subscriber that comes
  # late. In real time, heli_sim runs once started, so scenario_node follows it.
  mapfile -t rec_args < <(node_args recorder)
  start recorder_node "$logs/recorder_node.log" \
    ros_run experiments recorder_node --ros-args --params-file "$params" -p "output:=$bag" \
    "${rec_args[@]+"${rec_args[@]}"}"
  mapfile -t ctl_args < <(node_args "$node")
  start "$node" "$logs/$node.log" ros_run "$package" "${node}_node" --ros-args \
    --params-file "$params" "${ctl_args[@]+"${ctl_args[@]}"}"
  wait_line "$logs/recorder_node.log" "recording [0-9]+ topics" recorder_node
  wait_node /recorder "/$node"
  mapfile -t sim_args < <(node_args heli_sim)
  start heli_sim "$logs/heli_sim.log" ros_run heli_sim heli_sim_node --ros-args \
    --params-file "$params" -p startup_timeout:=60.0 "${sim_args[@]+"${sim_args[@]}"}"
  [ "$mode" = lockstep ] || wait_node /heli_sim
  mapfile -t scn_args < <(node_args scenario_node)
  start scenario_node "$logs/scenario_node.log" ros_run experiments scenario_node \
    --ros-args --params-file "$params" -p wait_timeout:=60.0 "${scn_args[@]+"${scn_args[@]}"}"
  finish "${PIDS[-1]}"
  scenario_status=$FINISH_STATUS
  if [ "$scenario_status" != 0 ]; then
    say "scenario_node exited (status $scenario_status); its last lines ($logs/scenario_node.log):"
    tail -n 15 "$logs/scenario_node.log" >&2
    exit 1
  fi
  fail_if_dead
  stop_others_then_recorder "$bag"
  grep -Eq "finished" "$logs/recorder_node.log" || {
    say "recorder_node did not finish its bag; its last lines:"
    tail -n 15 "$logs/recorder_node.log" >&2
    exit 1
  }
  say "$run: done, bag $bag"
done <<<"$plan"

if [ "$report" = 1 ]; then
  "$PY" -m experiments.graph_plan metrics "$out" >/dev/null
  "$PY" -m experiments.cli report "$out"
fi
