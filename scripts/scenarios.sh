#!/usr/bin/env bash
# The seed's scenario study (Mission Development: baseline, thrust on a ballistic parachute,
# hover and thrust laterally, the one-turn lifting parachute) on the bundled handoff states.
#
#   scripts/scenarios.sh [NAME]        the study: N (235) states sampled uniformly from
#                                      the bundled 2,001 with seed SEED (0), every scenario's
#                                      $search solved per state, into runs/NAME (default
#                                      NAME: scenarios); then the PSO comparison on the
#                                      PSO (10) states of a separate study per scenario
#   QUICK=1 scripts/scenarios.sh       40 states, no PSO (runs/scenarios40)
#
# Both steps are resumable: rerunning the same command continues where it stopped (each
# (scenario, state) is one part file, written when it finishes), so a study stopped by a
# deadline can be finished later and collates into the same table.
#
# Environment: N, SEED, WORKERS (default 2), ONLY (space-separated scenarios, default all),
# PSO (states compared with PSO, 0 to skip; default 10), PSO_ONLY (default "baseline hover
# chute_thrust": a targeting, the hover's part 1 and the optimization with the seed's first
# guesses), RUNS (default runs).
#
# The table of docs/results.md: python -c "import sys; sys.path.insert(0, 'scripts');
#   from _scenarios_table import scenarios_table; print(scenarios_table('runs/scenarios'))"
set -euo pipefail
cd "$(dirname "$0")/.."

RUNS=${RUNS:-runs}
WORKERS=${WORKERS:-2}
SEED=${SEED:-0}
if [[ "${QUICK:-0}" == "1" ]]; then
  N=${N:-40}
  PSO=${PSO:-0}
  NAME=${1:-scenarios40}
else
  N=${N:-235}
  PSO=${PSO:-10}
  NAME=${1:-scenarios}
fi
ONLY_OPT=()
for s in ${ONLY:-}; do ONLY_OPT+=(--only "$s"); done
PY=${PYTHON:-python3}

start=$(date +%s)
"$PY" -m mplcli scenarios -n "$N" --seed "$SEED" --workers "$WORKERS" "${ONLY_OPT[@]}" \
  -o "$RUNS/$NAME" --quiet
echo "study: $(( $(date +%s) - start )) s wall"

if [[ "$PSO" != "0" ]]; then
  # the same deck problems (variables, bounds, cost, end conditions as penalties) solved by
  # mplcli.pso beside the search, flights counted for both: one study per scenario, into
  # RUNS/NAME-pso-SCENARIO, which the table reads
  for s in ${PSO_ONLY:-baseline hover chute_thrust}; do
    start=$(date +%s)
    "$PY" -m mplcli scenarios -n "$PSO" --seed "$SEED" --workers "$WORKERS" \
      --only "$s" --pso "$PSO" -o "$RUNS/$NAME-pso-$s" --no-plots --quiet
    echo "PSO comparison, $s: $(( $(date +%s) - start )) s wall"
  done
fi

"$PY" - "$RUNS/$NAME" <<'EOF'
import sys
sys.path.insert(0, "scripts")
from _scenarios_table import scenarios_table
print(scenarios_table(sys.argv[1]), end="")
EOF
