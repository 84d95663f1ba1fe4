#!/usr/bin/env bash
# The seed's robustness experiment "infeasible reference": position discontinuities injected
# into the reference (fwctl plan --jump S N E D); the NMPC keeps flying a dynamically feasible
# path and rejoins the reference. Outputs go to ${OUT:-./out}; QUICK=1 flies 16 s (first jump only).
set -euo pipefail

source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/../common.sh"
if [[ "$QUICK" == "1" ]]; then DURATION=16; else DURATION=45; fi

# 1. The 150 m circle at 22 m/s with three jumps (arc length S in m, then the offset N E D in m
#    applied to the rest of the path): 25 m sideways at 150 m, 15 m up at 450 m, and back at
#    700 m (net zero, so that the closed circle does not jump again where it wraps around).
#    The plan reports itself infeasible (position_jump violations) and is written anyway.
fwctl plan --aircraft aerosonde --shape circle --radius 150 --airspeed 22 \
    --jump 150 0 25 0 --jump 450 0 0 -15 --jump 700 0 -25 15 -o "$OUT/plan.mcap" | tee "$OUT/plan.txt"

# 2. Fly it in 6 m/s wind towards east with the paper's wind-aware sampling.
fwctl sim --plan "$OUT/plan.mcap" --aircraft aerosonde --wind 0,6,0 --sampling wind-aware \
    --duration "$DURATION" -o "$OUT/flight.mcap"

# 3. Score (cross-track error to the jumping path, max alpha) and the recovery figure.
fwctl score "$OUT/flight.mcap" --plot "$OUT/plots" | tee "$OUT/score.txt"
"$PYTHON" "$HERE/recovery_figure.py" "$OUT/flight.mcap" "$OUT/recovery.png" | tee "$OUT/recovery.txt"
cp "$HERE/foxglove_layout.json" "$OUT/foxglove_layout.json"
echo "wrote $OUT/recovery.png; open $OUT/flight.mcap in Foxglove with $OUT/foxglove_layout.json" >&2
