#!/usr/bin/env bash
# A live run whose EPSAC strategy is switched from the shell mid-run:
#
#   scripts/switch_strategy.sh [--out DIR] [--at SECONDS] [--to STRATEGY]
#                              [--scenario S] [--controller NAME]
#
# Runs SCENARIO's controller (default: exp2_constrained, solidary-constrained) in real
# time through scripts/run_experiment.sh and, once the sim time on clock reaches
# --at (default 6 s), sets the controller node's strategy from the shell
# (`ros2 param set /epsac strategy selfish`, or ros2z). The bag records the change
# (diagnostics' strategy from then on, run.yaml's parameter_changes), the report and
# figures follow. DIR default: out/switch_strategy.
set -euo pipefail
PROG=switch_strategy.sh
# shellcheck source=scripts/graph_lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/graph_lib.sh"

out=out/switch_strategy at=6 to=selfish scenario=exp2_constrained controller=solidary-constrained
while [ "$#" -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --at) at=$2; shift 2 ;;
    --to) to=$2; shift 2 ;;
    --scenario) scenario=$2; shift 2 ;;
    --controller) controller=$2; shift 2 ;;
    -h|--help) sed -n '2,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument $1 (see --help)" ;;
  esac
done
case "$at" in ''|*[!0-9]*) die "--at: expected whole seconds, got $at" ;; esac
mkdir -p "$out/logs"
out=$(cd "$out" && pwd)
ensure_router "$out/logs/switch.$$"
export HELI_ROUTER_ENDPOINT=${HELI_ROUTER_ENDPOINT:-tcp/localhost:7447}

start run_experiment.sh "$out/logs/run_experiment.log" \
  "$graph_root/scripts/run_experiment.sh" "$scenario" --realtime --controller "$controller" \
  --out "$out"
say "waiting for sim time $at s"
deadline=$((SECONDS + WAIT_TIMEOUT + at))
until sec=$(ros_clock_sec 2>/dev/null) && [ -n "$sec" ] && [ "$sec" -ge "$at" ]; do
  fail_if_dead
  [ "$SECONDS" -lt "$deadline" ] || die "sim time $at s not reached within $((WAIT_TIMEOUT + at)) s"
done
say "sim time ${sec} s: ros param set /epsac strategy $to"
ros_param_set /epsac strategy "$to" >&2 || die "the change was refused (see above)"
wait "${PIDS[0]}" || { tail -n 20 "$out/logs/run_experiment.log" >&2; die "the run failed"; }
PIDS=() NAMES=() LOGS=()
grep -v '^$' "$out/logs/run_experiment.log" >&2 || true
