#!/usr/bin/env bash
# Regenerate the pictures of the paper scenarios (issues 5 and 13), under recordings/:
#   recordings/<name>.rrd, recordings/<name>.json        (laneless run)
#   recordings/figures/<name>/*.png                       (laneless figures; formation snapshots before,
#                                                          during and after the first event, unless AT says)
#   recordings/snapshots/<name>_t<T>.png                  (laneless snapshot, headless rerun viewer)
# paper_obstacle's v_y figure gets a no-obstacle reference run (its events removed with --set events=[]).
# Usage: scripts/paper_pictures.sh [SCENARIO_NAME...]
#   LANELESS=path/to/laneless picks the command (default: the repository's .venv, else laneless on PATH).
# The snapshots need a Vulkan driver (Debian: apt-get install -y mesa-vulkan-drivers libvulkan1); without
# one they are skipped with a note and the rest is still made.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
if [[ -n ${LANELESS:-} ]]; then L=$LANELESS
elif [[ -x .venv/bin/laneless ]]; then L=.venv/bin/laneless
else L=laneless
fi
command -v "$L" >/dev/null || { echo "paper_pictures.sh: no laneless command ($L); set LANELESS=..." >&2; exit 2; }
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(paper_steady paper_formation_change paper_obstacle paper_lane_change paper_lane_change_hold)

# Formation snapshot times where the defaults (before, during, after the first event) are not wanted:
# paper_steady has no event; these are the paper's t = 0, 2000, 5000.
declare -A AT=( [paper_steady]="0 2000 5000" )
# Snapshot times: while the event acts (car 12 passes the rock at ~250-400 s; car 6 changes lane 100-500 s).
declare -A SNAP=( [paper_steady]=300 [paper_formation_change]=600 [paper_obstacle]=300
                  [paper_lane_change]=300 [paper_lane_change_hold]=300 )
mkdir -p recordings/snapshots
for s in "${names[@]}"; do
    f="scenarios/$s.yaml"
    [[ -f "$f" ]] || { echo "skip $s: no $f"; continue; }
    echo "== $s"
    "$L" run "$f" --out "recordings/$s.rrd" --summary "recordings/$s.json" | tail -4
    ref=()
    if [[ $s == paper_obstacle ]]; then
        "$L" run "$f" --set 'events=[]' --out "recordings/${s}_reference.rrd" --no-theory >/dev/null
        ref=(--reference "recordings/${s}_reference.rrd")
    fi
    at=()
    for t in ${AT[$s]:-}; do at+=(--at-s "$t"); done
    "$L" figures "recordings/$s.rrd" --out "recordings/figures/$s" "${at[@]}" "${ref[@]}"
    snap="recordings/snapshots/${s}_t${SNAP[$s]:-300}.png"
    if ! "$L" snapshot "recordings/$s.rrd" --at-s "${SNAP[$s]:-300}" --png "$snap"; then
        echo "note: no snapshot of $s (see the message above)"
    fi
    "$L" inspect "recordings/$s.rrd" | tail -3
done
