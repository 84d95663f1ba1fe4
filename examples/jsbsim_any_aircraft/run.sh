#!/usr/bin/env bash
# Fly any JSBSim aircraft with the NMPC, end to end:
#   1. fwctl aircraft from-jsbsim: an fwctl aircraft file from JSBSim's own model (mass, inertia,
#      geometry, FCS map, derivatives linearised about JSBSim's trim, a fitted thrust model);
#   2. plan a level circle of the radius of a 30 deg bank at the file's cruise airspeed;
#   3. fly it with the NMPC (its model: the converted file) against JSBSim as the plant, in calm
#      air and in a wind of 30 % of cruise (wind-triangle sampling);
#   4. score both; pass only if the position RMSE after 10 s stays below 3 m, the mean airspeed
#      error below 1 m/s and alpha below stall - 2 deg (fwctl score exits 3 otherwise).
#   5. with CHAIN=1, the whole chain on the aircraft fwctl did not model: an identification flight
#      on JSBSim (the standard sequence, light turbulence) written as a PX4 ULog -> fwctl sysid
#      from a base wrong by 25 % in every aerodynamic coefficient -> the identified file flies the
#      same circle, calm and in wind, on JSBSim; pass only if each position RMSE is within
#      FACTOR (1.5) x the converted file's.
# MODEL is any JSBSim aircraft bundled with the jsbsim package (J3Cub by default; try c172p) or a
# path to .../aircraft/NAME/NAME.xml. Outputs go to ${OUT:-./out}. QUICK=1 flies 20 s, else 60 s
# (the identification flight is the sequence's own length either way).
set -euo pipefail

source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/../common.sh"
MODEL="${MODEL:-J3Cub}"
CHAIN="${CHAIN:-0}"
FACTOR="${FACTOR:-1.5}"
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
[[ "$CHAIN" == "1" ]] || exit 0

# 5. The chain. The base: the converted file with every aerodynamic coefficient x 1.25, so that
#    what the data cannot identify is kept from a wrong value, not from the truth.
"$PYTHON" -c "import sys; from fwctl.aircraft import load_aircraft, aircraft_to_toml
open(sys.argv[2], 'w').write(aircraft_to_toml(load_aircraft(sys.argv[1]).scaled(aero=1.25),
    header='# ' + sys.argv[1] + ' with every aerodynamic coefficient x 1.25: the base of the chain'))" \
    "$OUT/plane.toml" "$OUT/base.toml"
#    Identification flight: the manoeuvres on top of the NMPC, on the identification circle (15 deg
#    of bank at cruise), light Dryden turbulence, written as the PX4 ULog sysid reads.
fwctl sim --aircraft "$OUT/plane.toml" --plant "jsbsim:$MODEL" --home "$HOME_LLA" --excite sequence \
    --turbulence light --seed 1 --ulog "$OUT/identification.ulg" --tlog "$OUT/identification.tlog" \
    -o "$OUT/identification.mcap"
fwctl sysid "$OUT/identification.ulg" --base "$OUT/base.toml" -o "$OUT/identified.toml" \
    --report "$OUT/sysid.mcap" | tee "$OUT/sysid.txt"
#    The same identification from the ULog and the tlog, per coefficient against the converted file.
fwctl sysid "$OUT/identification.ulg" --base "$OUT/base.toml" -o "$OUT/identified_ulog.toml" --format json \
    > "$OUT/sysid_ulog.json" 2> /dev/null
fwctl sysid "$OUT/identification.tlog" --base "$OUT/base.toml" -o "$OUT/identified_tlog.toml" --format json \
    > "$OUT/sysid_tlog.json" 2> /dev/null
"$PYTHON" "$HERE/coefficients.py" "$OUT/plane.toml" "$OUT/sysid_ulog.json" "$OUT/sysid_tlog.json" \
    | tee "$OUT/coefficients.txt"
: > "$OUT/chain.txt"
declare -A LIMITS
for case in calm wind; do
    if [[ "$case" == calm ]]; then W="0,0,0"; else W="0,$WIND,0"; fi
    fwctl sim --plan "$OUT/plan.mcap" --aircraft "$OUT/identified.toml" --plant "jsbsim:$MODEL" --wind "$W" \
        --home "$HOME_LLA" --sampling wind-triangle --duration "$DURATION" -o "$OUT/flight_identified_$case.mcap"
    fwctl score "$OUT/flight_$case.mcap" --from 10 --format json > "$OUT/score_$case.json"
    fwctl score "$OUT/flight_identified_$case.mcap" --from 10 --format json > "$OUT/score_identified_$case.json"
    LIMITS[$case]="$("$PYTHON" "$HERE/../sysid_to_flight/rmse_limit.py" "$OUT/score_$case.json" "$FACTOR")"
    IDENT="$("$PYTHON" "$HERE/../sysid_to_flight/rmse_limit.py" "$OUT/score_identified_$case.json" 1)"
    echo "$case: identified model ${IDENT} m, limit ${FACTOR} x converted file's = ${LIMITS[$case]} m" | tee -a "$OUT/chain.txt"
done
fwctl score "$OUT/flight_identified_calm.mcap" "$OUT/flight_identified_wind.mcap" --from 10 | tee "$OUT/score_identified.txt"
for case in calm wind; do  # exit 3 when a case exceeds its limit (after the table above is written)
    fwctl score "$OUT/flight_identified_$case.mcap" --from 10 --max-position-rmse "${LIMITS[$case]}" > /dev/null
done
echo "jsbsim_any_aircraft: the model identified from a JSBSim $MODEL flight flies within ${FACTOR}x of the converted file's position RMSE" | tee -a "$OUT/chain.txt"
