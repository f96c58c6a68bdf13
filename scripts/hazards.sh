#!/usr/bin/env bash
# The hazard-avoidance table of docs/results.md (#20, item 5): 500 bundled handoff states
# (rows 0-499 of mplcli/data/handoff_states.parquet), one dispersed descent each (seed 5150;
# the tuning used seed 4242, rows 1000-1099 and terrain seeds 100+), under the replan
# guidance with the wire fired at full inflation, each state over its own synthetic patch
# (terrain seed 20000 + state) with craters at 4 % of geometric saturation; without and with
# hazard avoidance, with the finer navigation (1.67 m per axis, margin 5 m = 3 sigma) and,
# on the first BUNDLED_N (200) of those states, with the bundled one (13.3 m per axis,
# margin 40 m = 3 sigma).
#
#   bash scripts/hazards.sh            (WORKERS=2 by default; RUNS=runs; BUNDLED=0 skips
#                                       the bundled navigation)
# then: python3 scripts/results.py --write docs/results.md
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-runs}/hz"
workers="${WORKERS:-2}"
mkdir -p "$runs"
states="$runs/states500.parquet"
take() { [ -f "$2" ] || python3 -c "import pandas as pd, sys; pd.read_parquet('mplcli/data/handoff_states.parquet').iloc[:int(sys.argv[1])].to_parquet(sys.argv[2])" "$1" "$2"; }
take 500 "$states"
bundled_n="${BUNDLED_N:-200}"
bundled_states="$runs/states$bundled_n.parquet"
take "$bundled_n" "$bundled_states"
# the finer navigation, as scripts/closedloop.sh builds it
fine="$runs/dispersions_fine_nav.toml"
sed -e 's/^value = \[13.3, 13.3, 0.0\]/value = [1.67, 1.67, 0.0]/' \
    -e 's/^reason = "terrain-relative-navigation-class position knowledge: a 40 m requirement taken as 3 sigma horizontally/reason = "flight-performance variant: the 5 m Mars 2020 touchdown error taken as 3 sigma horizontally (an assumption, not the 40 m requirement)/' \
    mplcli/data/descent_dispersions.toml > "$fine"
grep -q '^value = \[1.67, 1.67, 0.0\]' "$fine" || { echo "hazards.sh: the bias line of descent_dispersions.toml changed; edit $fine by hand" >&2; exit 2; }
terrain="synthetic seed=20000 size_m=3000 spacing_m=2 crater_min_diameter_m=10 crater_max_diameter_m=500 crater_density_km2=0.06"
run() { python3 -m mplcli closed-loop "$@" --cases-per-state 1 --seed "${SEED:-5150}" --guidance replan --firewire 0 --terrain "$terrain" --terrain-per-state --workers "$workers" --quiet --no-plots > /dev/null; }
for avoid in "" --hazard-avoid; do
    run "$states" -o "$runs/finenav" --dispersions "$fine" --hazard-margin 5 $avoid
done
python3 scripts/hazard_coverage.py "$runs/finenav" --workers "$workers" > /dev/null
if [ "${BUNDLED:-1}" = 1 ]; then
    for avoid in "" --hazard-avoid; do
        run "$bundled_states" -o "$runs/bundled" --hazard-margin 40 $avoid
    done
    python3 scripts/hazard_coverage.py "$runs/bundled" --workers "$workers" > /dev/null
fi
echo "hazards.sh: runs in $runs; now: python3 scripts/results.py --write docs/results.md"
