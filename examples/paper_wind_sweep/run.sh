#!/usr/bin/env bash
# The seed's table "NMPC airspeed tracking and AoA performance": wind 2..10 m/s x {wind-aware
# sampling (the paper), no sampling (time), exact wind triangle, and the PX4-style baseline
# (NPFG + TECS + attitude/rate loops)} x wind directions, flown two ways:
#   as_fwctl  fwctl's defaults: the NMPC's surfaces applied directly, the true wind, the plan's
#             nominal inputs as u_ref, each strategy starting on its own reference, t = 0 scored;
#   as_paper  as the paper ran it: body rates + thrust through a PX4-like rate loop, PX4's
#             horizontal-only wind estimate, level trim as u_ref, every strategy (and the
#             baseline) starting from the same state (trim-on-plan), the first SKIP s not scored;
# then each table in the seed's layout, the airspeed-tracking figure (as the paper ran it) and
# the crosswind floor of the paper's sampling.
# Outputs go to ${OUT:-./out}. QUICK=1: winds 2 and 10, one direction, 8 s flights
# (the reproduction targets are then printed but not enforced: 8 s is a fraction of a lap).
# DURATION (scored seconds per flight; default 45, one lap), SKIP (default 2) and WORKERS
# (default: one per core) may be set.
set -euo pipefail

source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/../common.sh"
if [[ "$QUICK" == "1" ]]; then
    WINDS="2 10"; DIRECTIONS=1; DURATION="${DURATION:-8}"
else
    WINDS="2 4 6 8 10"; DIRECTIONS=4; DURATION="${DURATION:-45}"   # 45 s: a full lap of the 150 m circle
fi
SKIP="${SKIP:-2}"
WORKER_OPT=()
[[ -n "${WORKERS:-}" ]] && WORKER_OPT=(--workers "$WORKERS")
PAPER_OPTS=(--actuation rates --wind-estimate horizontal --u-ref trim --start trim-on-plan)
PAPER_DURATION="$("$PYTHON" -c "print($DURATION + $SKIP)")"
# The figure uses the strongest wind, blowing towards east (direction 90 deg, or 0 = north
# when only one direction is flown).
FIG_WIND="${WINDS##* }"
if [[ "$DIRECTIONS" -ge 4 ]]; then FIG_DIR=90; else FIG_DIR=0; fi
PIVOT=(--pivot-metric airspeed_error_mean_m_s --pivot-metric alpha_max_deg
       --pivot-metric position_rmse_m --pivot-metric cross_track_rmse_m)

# way NAME DURATION SKIP [sweep options...]: fly the grid (3 NMPC sampling strategies + the
# PX4-style baseline x winds x directions) into $OUT/NAME/sweep, score it from SKIP s on, print
# the pivot (rows = wind speed, column groups = sampling strategy) and check the targets.
way() {
    local name="$1" duration="$2" skip="$3"; shift 3
    local dir="$OUT/$name"
    mkdir -p "$dir"
    fwctl sweep --aircraft aerosonde --winds "$WINDS" --directions "$DIRECTIONS" --seeds 0 \
        --duration "$duration" --controller nmpc --controller px4 "${WORKER_OPT[@]}" "$@" -o "$dir/sweep"
    fwctl score "$dir/sweep/sweep.json" --skip "$skip" "${PIVOT[@]}" > "$dir/score.txt"
    fwctl score "$dir/sweep/sweep.json" --skip "$skip" "${PIVOT[@]}" --format markdown > "$dir/score.md"
    fwctl score "$dir/sweep/sweep.json" --skip "$skip" "${PIVOT[@]}" --format json > "$dir/score.json"
    echo "== $name: $* (flights of $duration s, scored from $skip s)"
    awk 'BEGIN { RS = "" } { last = $0 } END { print last }' "$dir/score.txt" | tee "$dir/table.txt"
    if [[ "$QUICK" == "1" ]]; then
        "$PYTHON" "$HERE/check_trend.py" "$dir/score.json" --aircraft aerosonde | tee "$dir/checks.txt" \
            || echo "QUICK=1: flights are shorter than a lap; the targets apply to the full run" >&2
    else
        "$PYTHON" "$HERE/check_trend.py" "$dir/score.json" --aircraft aerosonde | tee "$dir/checks.txt"
    fi
}

# 1. As fwctl ran it (its defaults), and as the paper ran it.
way as_fwctl "$DURATION" 0
way as_paper "$PAPER_DURATION" "$SKIP" "${PAPER_OPTS[@]}"

"$PYTHON" "$HERE/paper_table.py" \
    "As fwctl runs it (flights of $DURATION s, scored from t = 0)=$OUT/as_fwctl/score.json" \
    "As the paper ran it (${PAPER_OPTS[*]}; flights of $PAPER_DURATION s, scored from $SKIP s)=$OUT/as_paper/score.json" \
    | tee "$OUT/paper_table.md"

# 2. The airspeed-tracking figure as the paper ran it: with vs without wind adjustment (and the
#    wind triangle).
flight() { echo "$OUT/as_paper/sweep/w${FIG_WIND}_d${FIG_DIR}_$1_s0_rates_we-horizontal_uref-trim_start-trim-on-plan.mcap"; }
"$PYTHON" "$HERE/airspeed_figure.py" "$OUT/airspeed_tracking.png" \
    "with wind-aware sampling (the paper), ${FIG_WIND} m/s wind=$(flight wind-aware)" \
    "without sampling (time), ${FIG_WIND} m/s wind=$(flight time)" \
    "exact wind triangle, ${FIG_WIND} m/s wind=$(flight wind-triangle)"
echo "wrote $OUT/airspeed_tracking.png" >&2

# 3. The crosswind floor of the paper's sampling on this circle, and what gets under it.
"$PYTHON" "$HERE/crosswind_floor.py" --airspeed 22 --radius 150 | tee "$OUT/crosswind_floor.md"
