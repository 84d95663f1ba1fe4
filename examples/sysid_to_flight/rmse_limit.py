"""Print FACTOR times the 3D position RMSE (m) of a scored flight, for ``fwctl score
--max-position-rmse``.

Usage: python rmse_limit.py SCORE.json [FACTOR]   (SCORE.json: ``fwctl score FLIGHT --format json``)
"""

from __future__ import annotations

import json
import sys


def main() -> None:
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__.strip())
    with open(sys.argv[1], encoding="utf-8") as fh:
        doc = json.load(fh)
    factor = float(sys.argv[2]) if len(sys.argv) == 3 else 1.5
    rmse = doc["flights"][0]["metrics"]["position_rmse_m"]["value"]
    print(f"{factor * rmse:.6f}")


if __name__ == "__main__":
    main()
