#!/usr/bin/env bash
# Quickstart: plan, fly and score the default mission (Aerosonde, 150 m circle at 22 m/s, 8 m/s
# wind towards east, the paper's wind-aware sampling), then write PNG plots.
# Outputs go to ${OUT:-./out}; QUICK=1 flies 20 s instead of 60 s.
set -euo pipefail

OUT="${OUT:-./out}"
QUICK="${QUICK:-0}"
mkdir -p "$OUT"
if [[ "$QUICK" == "1" ]]; then DURATION=20; else DURATION=60; fi

# 1. Plan: a flatness-based reference (geometry, full reference state, nominal inputs).
fwctl plan --aircraft aerosonde --shape circle --radius 150 --airspeed 22 -o "$OUT/plan.mcap"

# 2. Fly it with the NMPC in 8 m/s wind (NED, the direction the air moves TOWARDS: east).
fwctl sim --plan "$OUT/plan.mcap" --aircraft aerosonde --wind 0,8,0 --sampling wind-aware \
    --duration "$DURATION" -o "$OUT/flight.mcap"

# 3. Score it: the metric table on stdout (kept in score.txt), PNG figures in plots/, and a
#    PASS/FAIL exit code (3) against the thresholds (16 deg stall minus a 3 deg margin).
fwctl score "$OUT/flight.mcap" --plot "$OUT/plots" \
    --max-airspeed-error 1.5 --max-alpha-deg 13 | tee "$OUT/score.txt"

cp "$(dirname "${BASH_SOURCE[0]}")/foxglove_layout.json" "$OUT/foxglove_layout.json"
echo "open $OUT/flight.mcap in Foxglove and import $OUT/foxglove_layout.json" >&2
