#!/usr/bin/env bash
# The seed's table "NMPC airspeed tracking and AoA performance": wind 2..10 m/s x {wind-aware
# sampling (the paper), no sampling (time), exact wind triangle, and the PX4-style baseline
# (NPFG + TECS + attitude/rate loops)} x wind directions, then the table in the seed's layout
# and the airspeed-tracking figure (with vs without adjustment).
# Outputs go to ${OUT:-./out}. QUICK=1: winds 2 and 10, one direction, 8 s flights
# (the reproduction targets are then printed but not enforced: 8 s is a fraction of a lap).
set -euo pipefail

source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/../common.sh"
if [[ "$QUICK" == "1" ]]; then
    WINDS="2 10"; DIRECTIONS=1; DURATION=8
else
    WINDS="2 4 6 8 10"; DIRECTIONS=4; DURATION=45   # 45 s: a full lap of the 150 m circle
fi
# The figure uses the strongest wind, blowing towards east (direction 90 deg, or 0 = north
# when only one direction is flown).
FIG_WIND="${WINDS##* }"
if [[ "$DIRECTIONS" -ge 4 ]]; then FIG_DIR=90; else FIG_DIR=0; fi

# 1. Fly the grid in parallel (one process per core): 3 NMPC sampling strategies + the PX4-style
#    baseline x winds x directions.
fwctl sweep --aircraft aerosonde --winds "$WINDS" --directions "$DIRECTIONS" --seeds 0 \
    --duration "$DURATION" --controller nmpc --controller px4 -o "$OUT/sweep"

# 2. Score it. The full output (one column per flight, then the pivot) goes to files; the pivot
#    (rows = wind speed, column groups = sampling strategy) is printed.
PIVOT=(--pivot-metric airspeed_error_mean_m_s --pivot-metric alpha_max_deg
       --pivot-metric position_rmse_m --pivot-metric cross_track_rmse_m)
fwctl score "$OUT/sweep/sweep.json" "${PIVOT[@]}" > "$OUT/score.txt"
fwctl score "$OUT/sweep/sweep.json" "${PIVOT[@]}" --format markdown > "$OUT/score.md"
fwctl score "$OUT/sweep/sweep.json" "${PIVOT[@]}" --format json > "$OUT/score.json"
awk 'BEGIN { RS = "" } { last = $0 } END { print last }' "$OUT/score.txt" | tee "$OUT/table.txt"

# 3. The airspeed-tracking figure: with vs without wind adjustment (and the wind triangle).
flight() { echo "$OUT/sweep/w${FIG_WIND}_d${FIG_DIR}_$1_s0.mcap"; }
"$PYTHON" "$HERE/airspeed_figure.py" "$OUT/airspeed_tracking.png" \
    "with wind-aware sampling (the paper), ${FIG_WIND} m/s wind=$(flight wind-aware)" \
    "without sampling (time), ${FIG_WIND} m/s wind=$(flight time)" \
    "exact wind triangle, ${FIG_WIND} m/s wind=$(flight wind-triangle)"
echo "wrote $OUT/airspeed_tracking.png" >&2

# 4. The reproduction targets (non-zero exit if one is missed in the full run).
if [[ "$QUICK" == "1" ]]; then
    "$PYTHON" "$HERE/check_trend.py" "$OUT/score.json" --aircraft aerosonde | tee "$OUT/checks.txt" \
        || echo "QUICK=1: flights are shorter than a lap; the targets apply to the full run" >&2
else
    "$PYTHON" "$HERE/check_trend.py" "$OUT/score.json" --aircraft aerosonde | tee "$OUT/checks.txt"
fi
