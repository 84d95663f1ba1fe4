#!/usr/bin/env bash
# From identification flight to flying with the identified model:
#   1. fly identification manoeuvres (multisines + 3-2-1-1 on every surface and the throttle on
#      top of the NMPC) on the 150 m circle in light turbulence, exported as a PX4 ULog;
#   2. fwctl sysid the ULog -> identified.toml (mass, inertia, geometry, thrust from aerosonde);
#   3. fly the quickstart mission with the identified model in the controller and the true
#      Aerosonde as the simulated plant, and once with the true model for comparison;
#   4. pass only if the identified model's position RMSE is within 1.5x of the true model's.
# Outputs go to ${OUT:-./out}. QUICK=1 flies 20 s missions instead of 60 s; the identification
# flight stays 60 s (a 30 s one identified worse: 1.58x, failing the check).
set -euo pipefail

source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/../common.sh"
FACTOR="${FACTOR:-1.5}"
EXCITE_S=60
if [[ "$QUICK" == "1" ]]; then MISSION_S=20; else MISSION_S=60; fi

# 1. Identification flight: light Dryden turbulence, 4 m/s wind towards east. Amplitude 2: the
#    ULog (like PX4) carries only the horizontal wind, so vertical gusts look like angle-of-attack
#    noise; larger manoeuvres keep that noise small next to the excitation (see README).
fwctl sim --aircraft aerosonde --excite multisine --excite-amplitude 2 --turbulence light --seed 1 \
    --wind 0,4,0 --duration "$EXCITE_S" --ulog "$OUT/flight.ulg" -o "$OUT/excitation.mcap"

# 2. Identify from the PX4 log.
fwctl sysid "$OUT/flight.ulg" --base aerosonde -o "$OUT/identified.toml" \
    --report "$OUT/sysid.mcap" --plot "$OUT/sysid_plots" | tee "$OUT/sysid.txt"

# 3. The quickstart mission, 8 m/s wind towards east, wind-aware sampling.
fwctl plan --aircraft aerosonde --shape circle --radius 150 --airspeed 22 -o "$OUT/plan.mcap"
fwctl sim --plan "$OUT/plan.mcap" --aircraft aerosonde --wind 0,8,0 --duration "$MISSION_S" \
    -o "$OUT/flight_true_model.mcap"
fwctl sim --plan "$OUT/plan.mcap" --aircraft "$OUT/identified.toml" --plant-aircraft aerosonde \
    --wind 0,8,0 --duration "$MISSION_S" -o "$OUT/flight_identified_model.mcap"

# 4. Score both side by side, then the check: exit code 3 from fwctl score if the identified
#    model's position RMSE exceeds FACTOR x the true model's.
fwctl score "$OUT/flight_true_model.mcap" "$OUT/flight_identified_model.mcap" \
    --plot "$OUT/plots" | tee "$OUT/score.txt"
fwctl score "$OUT/flight_true_model.mcap" --format json > "$OUT/score_true_model.json"
LIMIT="$("$PYTHON" "$HERE/rmse_limit.py" "$OUT/score_true_model.json" "$FACTOR")"
echo "position RMSE limit: ${FACTOR} x true model's = ${LIMIT} m" | tee "$OUT/check.txt"
fwctl score "$OUT/flight_identified_model.mcap" --max-position-rmse "$LIMIT" \
    --format json > "$OUT/score_identified_model.json"
echo "PASS: the identified model flies within ${FACTOR}x of the true model's position RMSE" \
    | tee -a "$OUT/check.txt"
