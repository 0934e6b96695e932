#!/usr/bin/env bash
# Regenerate the pictures of issue 5 for every paper scenario that exists, under recordings/:
#   recordings/<name>.rrd, recordings/<name>.json        (laneless run)
#   recordings/figures/<name>/*.png                       (laneless figures)
#   recordings/snapshots/<name>_t<T>.png                  (laneless snapshot, headless rerun viewer)
# paper_obstacle's v_y figure gets a no-obstacle reference run (its events removed with --set events=[]).
# Usage: scripts/paper_pictures.sh [SCENARIO_NAME...]   (LANELESS=path/to/laneless to pick the binary)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
L="${LANELESS:-laneless}"
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(paper_steady paper_formation_change paper_obstacle paper_lane_change paper_lane_change_hold)

declare -A AT=( [paper_steady]="0 2000 5000" [paper_formation_change]="90 600 3000"
                [paper_obstacle]="90 600 3000" [paper_lane_change]="90 300 3000" [paper_lane_change_hold]="90 300 3000" )
declare -A SNAP=( [paper_steady]=300 [paper_formation_change]=300 [paper_obstacle]=400
                  [paper_lane_change]=300 [paper_lane_change_hold]=300 )

for s in "${names[@]}"; do
    f="scenarios/$s.yaml"
    [[ -f "$f" ]] || { echo "skip $s: no $f"; continue; }
    echo "== $s"
    "$L" run "$f" --out "recordings/$s.rrd" --summary "recordings/$s.json"
    ref=()
    if [[ $s == paper_obstacle ]]; then
        if "$L" run "$f" --set 'events=[]' --out "recordings/${s}_reference.rrd" --no-theory >/dev/null; then
            ref=(--reference "recordings/${s}_reference.rrd")
        fi
    fi
    at=()
    for t in ${AT[$s]:-0}; do at+=(--at-s "$t"); done
    "$L" figures "recordings/$s.rrd" --out "recordings/figures/$s" "${at[@]}" "${ref[@]}"
    "$L" snapshot "recordings/$s.rrd" --at-s "${SNAP[$s]:-300}" --png "recordings/snapshots/${s}_t${SNAP[$s]:-300}.png"
    "$L" inspect "recordings/$s.rrd" | tail -3
done
