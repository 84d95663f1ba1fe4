#!/usr/bin/env bash
# Fly any JSBSim aircraft with the NMPC, end to end:
#   1. fwctl aircraft from-jsbsim: an fwctl aircraft file from JSBSim's own model (mass, inertia,
#      geometry, FCS map, derivatives linearised about JSBSim's trim, a fitted thrust model);
#   2. plan a level circle of the radius of a 30 deg bank at the file's cruise airspeed;
#   3. fly it with the NMPC (its model: the converted file) against JSBSim as the plant, in calm
#      air and in a wind of 30 % of cruise (wind-triangle sampling);
#   4. score both; pass only if the position RMSE after 10 s stays below 3 m, the mean airspeed
#      error below 1 m/s and alpha below stall - 2 deg (fwctl score exits 3 otherwise).
# MODEL is any JSBSim aircraft bundled with the jsbsim package (J3Cub by default; try c172p) or a
# path to .../aircraft/NAME/NAME.xml. Outputs go to ${OUT:-./out}. QUICK=1 flies 20 s, else 60 s.
set -euo pipefail

source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/../common.sh"
MODEL="${MODEL:-J3Cub}"
if [[ "$QUICK" == "1" ]]; then DURATION=20; else DURATION=60; fi

# 1. The converted aircraft, and its trim and modes as fwctl sees them.
fwctl aircraft from-jsbsim "$MODEL" -o "$OUT/plane.toml" | tee "$OUT/from_jsbsim.txt"
fwctl aircraft trim --aircraft "$OUT/plane.toml" | tee "$OUT/trim.txt"
fwctl aircraft modes --aircraft "$OUT/plane.toml" | tee "$OUT/modes.txt"

# 2. The circle: radius of a 30 deg bank at cruise; wind of 30 % of cruise towards east.
read -r CRUISE RADIUS STALL WIND < <("$PYTHON" "$HERE/circle.py" "$OUT/plane.toml")
fwctl plan --aircraft "$OUT/plane.toml" --shape circle --radius "$RADIUS" --airspeed "$CRUISE" \
    --altitude 300 -o "$OUT/plan.mcap"

# 3. Fly it on JSBSim, from a home at sea level: the 300 m of the plan is then the altitude the
#    file was converted at (its air density; from-jsbsim --altitude converts elsewhere).
HOME_LLA="47.397742,8.545594,0"
for case in calm wind; do
    if [[ "$case" == calm ]]; then W="0,0,0"; else W="0,$WIND,0"; fi
    fwctl sim --plan "$OUT/plan.mcap" --aircraft "$OUT/plane.toml" --plant "jsbsim:$MODEL" --wind "$W" \
        --home "$HOME_LLA" --sampling wind-triangle --duration "$DURATION" --ulog "$OUT/flight_$case.ulg" -o "$OUT/flight_$case.mcap"
done

# 4. Score side by side, then the thresholds (exit code 3 when one fails).
fwctl score "$OUT/flight_calm.mcap" "$OUT/flight_wind.mcap" --from 10 --plot "$OUT/plots" | tee "$OUT/score.txt"
ALPHA_MAX="$("$PYTHON" -c "print($STALL - 2.0)")"
for case in calm wind; do
    fwctl score "$OUT/flight_$case.mcap" --from 10 --max-position-rmse 3.0 --max-airspeed-error 1.0 \
        --max-alpha-deg "$ALPHA_MAX" > /dev/null
done
echo "jsbsim_any_aircraft: $MODEL flown on JSBSim within 3 m, 1 m/s and stall - 2 deg (outputs in $OUT)"
