#!/usr/bin/env bash
# The paper reproduction through the node graph, one process per node:
#
#   scripts/reproduce_paper.sh [--out DIR] [--jobs N]
#
# Both experiments (exp1_lqr_vs_clipping, exp2_constrained) and exp2 on the Table I plant
# (the extra `heli-experiments reproduce` runs too), every controller, each scenario by
# scripts/run_experiment.sh in lockstep on a router and domain of its own (N at a time,
# default 3: all at once); then DIR/metrics.json (Table II: exp2_constrained), DIR/report.md
# and DIR/figures/. The outputs are built beside DIR and replace DIR's bags/, figures/,
# metrics.json and report.md only when everything succeeded.
set -euo pipefail
PROG=reproduce_paper.sh
# shellcheck source=scripts/graph_lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/graph_lib.sh"

out=out/reproduction jobs=${HELI_JOBS:-3}
while [ "$#" -gt 0 ]; do
  case "$1" in
    --out) [ "$#" -ge 2 ] || die "--out needs a directory"; out=$2; shift 2 ;;
    --jobs) [ "$#" -ge 2 ] || die "--jobs needs a number"; jobs=$2; shift 2 ;;
    -h|--help) sed -n '2,11p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument $1 (see --help)" ;;
  esac
done
case "$jobs" in ''|*[!0-9]*|0) die "--jobs: expected a whole number >= 1, got $jobs" ;; esac
mkdir -p "$out"
out=$(cd "$out" && pwd)
tmp="$out.partial-$$"
rm -rf "$tmp"
mkdir -p "$tmp"
at_exit() { rm -rf "$tmp"; }  # run by graph_lib's exit trap, once every run is stopped

"$PY" -m experiments.graph_plan table-i exp2_constrained "$tmp/scenarios/exp2_constrained_table_i.yaml" >/dev/null
scenarios=(exp1_lqr_vs_clipping exp2_constrained "$tmp/scenarios/exp2_constrained_table_i.yaml")
domain=${ROS_DOMAIN_ID:-0}
i=0
for sc in "${scenarios[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do
    wait -n || die "a scenario failed (see its lines above)"
  done
  i=$((i + 1))
  say "[$i/${#scenarios[@]}] ${sc##*/}"
  # progress and a failing node's last lines come on stderr from run_experiment.sh itself
  start "${sc##*/}" - env -u ZENOH_SESSION_CONFIG_URI \
    "HELI_ROUTER_ENDPOINT=tcp/127.0.0.1:$(free_port)" "ROS_DOMAIN_ID=$(((domain + i) % 230))" \
    "$graph_root/scripts/run_experiment.sh" "$sc" --lockstep --out "$tmp" --no-report
done
for i in "${!PIDS[@]}"; do
  wait "${PIDS[$i]}" || die "${NAMES[$i]} failed (see its lines above)"
done
PIDS=() NAMES=() LOGS=()
"$PY" -m experiments.graph_plan metrics "$tmp" --table2 exp2_constrained >/dev/null
"$PY" -m experiments.cli report "$tmp" >/dev/null
for item in bags figures metrics.json report.md; do
  rm -rf "${out:?}/$item"
  mv "$tmp/$item" "$out/$item"
done
say "wrote $out/: $(find "$out/bags" -mindepth 1 -maxdepth 1 -type d | wc -l) bags, metrics.json, report.md, figures/"
