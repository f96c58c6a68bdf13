#!/usr/bin/env bash
# The whole MPL pipeline: dispersions -> reduce -> optimize -> report.
#
#   scripts/campaign.sh [NAME]          quick look (a few minutes on 2 cores)
#   FULL=1 scripts/campaign.sh [NAME]   the full campaign: 2001 dispersed entries, their
#                                       convex-hull reduction, the default PSO budget
#                                       (24 particles, up to 600 epochs per state)
#
# Everything lands in runs/NAME/ (default NAME: quick, or full with FULL=1):
#   handoff_states.parquet  the dispersed handoff states (mplcli dispersions)
#   reduced.parquet         the states on either convex hull plus their mean (mplcli reduce)
#   reduction.png           the seed's Figure 24
#   campaign/               mplcli optimize's output (manifest, results, trajectories,
#                           convergence, decks/state_NNN.inp)
#   report.txt, plots/      mplcli report's Table 3 and figures
#
# Environment: CASES (entries to fly), SEED (default 1), WORKERS (default: all CPUs),
# PARTICLES and EPOCHS (PSO budget per state), EXTRA (more mplcli optimize options).
# Rerunning the same command resumes an interrupted optimize where it stopped.
set -euo pipefail

if [[ "${FULL:-0}" == "1" ]]; then
  NAME=${1:-full}
  CASES=${CASES:-2001}
  BUDGET=()
  [[ -n "${PARTICLES:-}" ]] && BUDGET+=(--particles "$PARTICLES")
  [[ -n "${EPOCHS:-}" ]] && BUDGET+=(--epochs "$EPOCHS")
else
  NAME=${1:-quick}
  CASES=${CASES:-200}
  BUDGET=(--particles "${PARTICLES:-24}" --epochs "${EPOCHS:-150}")
fi
SEED=${SEED:-1}
OUT=runs/$NAME
mkdir -p "$OUT"
WORKERS_OPT=()
[[ -n "${WORKERS:-}" ]] && WORKERS_OPT=(--workers "$WORKERS")

echo "== dispersions: $CASES entries (seed $SEED) -> $OUT/handoff_states.parquet"
if [[ ! -f "$OUT/handoff_states.parquet" ]]; then
  mplcli dispersions -n "$CASES" --seed "$SEED" -o "$OUT/handoff_states.parquet"
else
  echo "   (exists; delete it to fly the entries again)"
fi

echo "== reduce: convex hulls in position and velocity space"
mplcli reduce "$OUT/handoff_states.parquet" -o "$OUT/reduced.parquet" --plot "$OUT/reduction.png"

echo "== optimize: one PSO per reduced state"
mplcli optimize "$OUT/reduced.parquet" --out "$OUT/campaign" --seed "$SEED" \
  "${BUDGET[@]}" "${WORKERS_OPT[@]}" ${EXTRA:-}

echo "== report"
mplcli report "$OUT/campaign" --plots "$OUT/plots" | tee "$OUT/report.txt"
