#!/usr/bin/env bash
# The closed-loop table of docs/results.md: all 2,001 bundled handoff states, one dispersed
# descent each (seed 5150, used in no tuning or choice of law; seed 4242 chose between laws),
# open loop and under the replan guidance (the controls' fire-wire time, and --firewire 0
# with the bundled and with a finer navigation).
#
#   bash scripts/closedloop.sh            (WORKERS=2 by default; RUNS=runs)
# then: python3 scripts/results.py --write docs/results.md
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-runs}/cl"
workers="${WORKERS:-2}"
states=mplcli/data/handoff_states.parquet
mkdir -p "$runs"
# the finer navigation: the bundled file with the horizontal position bias at 1.67 m per axis
# (the 5 m touchdown error of Mars 2020 taken as 3 sigma, an assumption)
fine="$runs/dispersions_fine_nav.toml"
sed -e 's/^value = \[13.3, 13.3, 0.0\]/value = [1.67, 1.67, 0.0]/' \
    -e 's/^reason = "terrain-relative-navigation-class position knowledge: a 40 m requirement taken as 3 sigma horizontally/reason = "flight-performance variant: the 5 m Mars 2020 touchdown error taken as 3 sigma horizontally (an assumption, not the 40 m requirement)/' \
    mplcli/data/descent_dispersions.toml > "$fine"
grep -q '^value = \[1.67, 1.67, 0.0\]' "$fine" || { echo "closedloop.sh: the bias line of descent_dispersions.toml changed; edit $fine by hand" >&2; exit 2; }
run() { python3 -m mplcli closed-loop "$states" --cases-per-state 1 --seed "${SEED:-5150}" --workers "$workers" --quiet "$@" > /dev/null; }
run -o "$runs/all" --guidance open
run -o "$runs/all" --guidance replan
run -o "$runs/fw0" --guidance replan --firewire 0 --compare "$runs/all"
run -o "$runs/finenav-fw0" --guidance replan --firewire 0 --dispersions "$fine"
echo "closedloop.sh: runs in $runs; now: python3 scripts/results.py --write docs/results.md"
