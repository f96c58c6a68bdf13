#!/usr/bin/env bash
# The reference-trajectory generator on the bundled data: training campaign -> first-order
# generator (densified, actively) -> selector network -> open-loop evaluation -> warm start.
#
#   scripts/generator.sh [NAME]          quick look (about 5 min on 2 cores): 16 training
#                                        states, small densification and selector
#   FULL=1 scripts/generator.sh [NAME]   the full recipe (several hours on 2 cores): 160
#                                        training states, 16,000 + 48,000 densification
#                                        states, an 8,000-state selector
#
# Steps (everything lands in runs/NAME/, default NAME: gen-quick, or gen-full with FULL=1):
#   train.parquet          a space-filling sample of the bundled handoff states
#                          (mplcli reduce --method uniform)
#   campaign/              their optimized controls (mplcli continuation: each swarm seeded
#                          from the nearest solved state)
#   mc_dense.parquet,      fresh Monte Carlo handoff states (mplcli dispersions, seeds 8001,
#   mc_screen.parquet,     8003 and 8004): none is a bundled state, so the held-out draw of
#   mc_select.parquet      evaluate-ann is unchanged
#   fo/                    the first-order generator: the campaign's sensitivities, then
#                          --densify on mc_dense
#   fo_screen/             --base fo, --densify on mc_screen with --densify-screen 100
#                          (active learning: only the states the model misses by > 100 m)
#   fo_select/             --base fo_screen with a selector network trained on mc_select
#   eval/                  mplcli evaluate-ann fo_select on 200 held-out bundled states
#   warm.parquet           mplcli bench warm-start fo_select (PSO evaluations to 10 m, cold
#                          against warm)
#
# Environment: WORKERS (default 2), SEED (default 0). Each step resumes or is skipped when
# its output exists: rerun the same command after an interruption.
set -euo pipefail

if [[ "${FULL:-0}" == "1" ]]; then
  NAME=${1:-gen-full}
  N_TRAIN=160; EPOCHS=300; DENSE=16000; ROUNDS=8; SCREEN=48000; SCREEN_ROUNDS=6
  SELECT=8000; EVAL=200; WARM=24; WARM_EPOCHS=200
else
  NAME=${1:-gen-quick}
  N_TRAIN=16; EPOCHS=100; DENSE=400; ROUNDS=2; SCREEN=800; SCREEN_ROUNDS=2
  SELECT=400; EVAL=50; WARM=4; WARM_EPOCHS=60
fi
WORKERS=${WORKERS:-2}
SEED=${SEED:-0}
OUT=runs/$NAME
mkdir -p "$OUT"

echo "== reduce: $N_TRAIN space-filling training states"
[[ -f "$OUT/train.parquet" ]] ||
  mplcli reduce --method uniform --n "$N_TRAIN" --seed "$SEED" -o "$OUT/train.parquet"

echo "== continuation: optimize them, each swarm seeded from the nearest solved state"
mplcli continuation "$OUT/train.parquet" --out "$OUT/campaign" --epochs "$EPOCHS" \
  --seed "$SEED" --quiet

echo "== dispersions: fresh Monte Carlo states for densification and the selector"
[[ -f "$OUT/mc_dense.parquet" ]] ||
  mplcli dispersions -n "$DENSE" --seed 8001 -o "$OUT/mc_dense.parquet" --no-progress
[[ -f "$OUT/mc_screen.parquet" ]] ||
  mplcli dispersions -n "$SCREEN" --seed 8003 -o "$OUT/mc_screen.parquet" --no-progress
[[ -f "$OUT/mc_select.parquet" ]] ||
  mplcli dispersions -n "$SELECT" --seed 8004 -o "$OUT/mc_select.parquet" --no-progress

FO=(mplcli train-ann "$OUT/campaign" --kind first-order --workers "$WORKERS" --seed "$SEED")
echo "== first-order generator, densified on $DENSE states"
[[ -f "$OUT/fo/first_order.json" ]] ||
  "${FO[@]}" -o "$OUT/fo" --densify "$DENSE" --densify-states "$OUT/mc_dense.parquet" \
    --densify-rounds "$ROUNDS"

echo "== active learning: $SCREEN more states, solving only those missed by > 100 m"
[[ -f "$OUT/fo_screen/first_order.json" ]] ||
  "${FO[@]}" -o "$OUT/fo_screen" --base "$OUT/fo" --densify "$SCREEN" \
    --densify-states "$OUT/mc_screen.parquet" --densify-rounds "$SCREEN_ROUNDS" \
    --densify-screen 100

echo "== selector network on $SELECT states (8 candidates each, flown once)"
[[ -f "$OUT/fo_select/first_order.json" ]] ||
  "${FO[@]}" -o "$OUT/fo_select" --base "$OUT/fo_screen" \
    --selector-states "$OUT/mc_select.parquet" --selector-n "$SELECT"

echo "== evaluate-ann: open loop on $EVAL held-out bundled states"
mplcli evaluate-ann "$OUT/fo_select" --n "$EVAL" --seed "$SEED" --out "$OUT/eval" --no-progress

echo "== bench warm-start: PSO evaluations to 10 m, cold against warm, $WARM held-out states"
mplcli bench warm-start "$OUT/fo_select" --n "$WARM" --epochs "$WARM_EPOCHS" --seed "$SEED" \
  --restarts -o "$OUT/warm.parquet" --no-progress
