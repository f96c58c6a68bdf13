#!/usr/bin/env bash
# The whole-set table of docs/results.md: campaigns over the bundled Monte Carlo set of
# 2,001 handoff states, warm-started from the bundled generator, seed 0:
#   warm60           a random sample of 60 states (numpy default_rng(16)), RK4 (the default)
#   warm60-adaptive  the same 60 states, --config adaptive (Dormand-Prince, npc(2) = 4)
#   all              all 2,001 states, the default configuration (RK4)
# Each is resumable: run the script again to go on where it stopped.
#
#   bash scripts/wholeset.sh          (WORKERS=2 by default; RUNS=runs; SAMPLE_ONLY=1: the
#                                      two 60-state campaigns only)
# then: python3 scripts/results.py --write docs/results.md
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-runs}/c2001"
workers="${WORKERS:-2}"
states=mplcli/data/handoff_states.parquet
mkdir -p "$runs"
python3 - "$states" "$runs/random60.parquet" <<'PY'
import sys
import numpy as np
import pandas as pd
table = pd.read_parquet(sys.argv[1])
rows = np.sort(np.random.default_rng(16).choice(len(table), 60, replace=False))
sample = table.iloc[rows].copy()
sample["source_index"] = rows
sample.to_parquet(sys.argv[2])
PY
opt() { python3 -m mplcli optimize --warm-start bundled --workers "$workers" --seed 0 --quiet "$@" > /dev/null; }
opt "$runs/random60.parquet" -o "$runs/warm60"
opt "$runs/random60.parquet" -o "$runs/warm60-adaptive" --config adaptive
if [ -z "${SAMPLE_ONLY:-}" ]; then
    opt "$states" -o "$runs/all"
fi
echo "wholeset.sh: campaigns in $runs; now: python3 scripts/results.py --write docs/results.md"
