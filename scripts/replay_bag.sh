#!/usr/bin/env bash
# The counterfactual through nodes: a recorded bag's joint_states, setpoint and
# disturbance played in lockstep (bag_player) into a controller node, recorded:
#
#   scripts/replay_bag.sh BAG --controller SPEC [--out DIR]
#
# SPEC as `heli-experiments counterfactual --controller` reads it (RECORDED, epsac, lqr,
# SCENARIO/CONTROLLER, FILE.yaml, each with :NAME=VALUE,...). Open loop: the plant never
# sees the commands. Writes DIR/bags/<bag>__cf_<controller>/ (default DIR: the bag's
# results directory) and prints the largest |motor_voltages| difference to the bag's.
set -euo pipefail
PROG=replay_bag.sh
# shellcheck source=scripts/graph_lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/graph_lib.sh"

bag="" spec="" out=""
while [ "$#" -gt 0 ]; do
  case "$1" in
    --controller) [ "$#" -ge 2 ] || die "--controller needs a SPEC"; spec=$2; shift 2 ;;
    --out) [ "$#" -ge 2 ] || die "--out needs a directory"; out=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) [ -z "$bag" ] || die "one BAG only"; bag=$1; shift ;;
  esac
done
if [ -z "$bag" ] || [ ! -d "$bag" ]; then die "BAG: give a bag directory (see --help)"; fi
[ -n "$spec" ] || die "--controller SPEC missing (see --help)"
bag=$(cd "$bag" && pwd)
[ -n "$out" ] || out=$(dirname "$(dirname "$bag")")
mkdir -p "$out/bags" "$out/logs" "$out/params"
out=$(cd "$out" && pwd)
params="$out/params/replay_$(basename "$bag").yaml"
plan=$("$PY" -m experiments.graph_plan replay "$bag" "$spec" "$params") || exit 1
IFS=$'\t' read -r run package node <<<"$plan"
ensure_router "$out/logs/router.$$"
logs="$out/logs/$run"
target="$out/bags/$run"
rm -rf "$target"
mkdir -p "$logs"
say "$run: recorder, $node, bag_player (lockstep)"
start recorder_node "$logs/recorder_node.log" ros_run experiments recorder_node --ros-args \
  --params-file "$params" -p "output:=$target"
start "$node" "$logs/$node.log" ros_run "$package" "${node}_node" --ros-args --params-file "$params"
wait_line "$logs/recorder_node.log" "recording [0-9]+ topics" recorder_node
wait_node /recorder "/$node"
start bag_player "$logs/bag_player.log" ros_run experiments bag_player --ros-args \
  --params-file "$params"
finish "${PIDS[-1]}"
[ "$FINISH_STATUS" = 0 ] || { tail -n 15 "$logs/bag_player.log" >&2; die "bag_player failed"; }
stop_all
grep -h "played" "$logs/bag_player.log" >&2 || true
say "$run: bag $target; largest |motor_voltages - recorded| $("$PY" -m experiments.graph_plan compare "$bag" "$target") V"
