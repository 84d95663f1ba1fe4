"""The seed's table with the PX4-style column, one Markdown table per scored sweep.

Usage: python paper_table.py TITLE=SCORE.json [TITLE=SCORE.json ...]

Each SCORE.json is ``fwctl score sweep.json --format json`` with the pivot metrics mean airspeed
error, max α, position RMSE and cross-track RMSE (run.sh's). Per cell: mean |V_a − V_ref| (m/s) /
max α (deg) / position RMSE (m) / cross-track RMSE (m), each the mean over the flights of the cell.
"""

from __future__ import annotations

import json
import sys

COLUMNS = (("wind-aware", "NMPC wind-aware"), ("time", "NMPC time"), ("wind-triangle", "NMPC wind-triangle"),
           ("px4", "PX4-style"))
METRICS = ("airspeed_error_mean_m_s", "alpha_max_deg", "position_rmse_m", "cross_track_rmse_m")
DIGITS = (3, 2, 3, 3)


def table(path: str) -> str:
    with open(path, encoding="utf-8") as fh:
        pivot = json.load(fh)["pivot"]
    cells = {(str(c[pivot["row_key"]]), c[pivot["col_key"]], c["metric"]): c["mean"] for c in pivot["cells"]}
    winds = sorted({r for r, _, _ in cells}, key=float)
    lines = ["| wind m/s | " + " | ".join(title for _, title in COLUMNS) + " |", "|---" * (len(COLUMNS) + 1) + "|"]
    for w in winds:
        row = []
        for col, _ in COLUMNS:
            vals = [cells.get((w, col, m)) for m in METRICS]
            row.append(" / ".join("-" if v is None else f"{v:.{d}f}" for v, d in zip(vals, DIGITS)))
        lines.append(f"| {w} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def main() -> int:
    if len(sys.argv) < 2 or any("=" not in a for a in sys.argv[1:]):
        print(__doc__, file=sys.stderr)
        return 2
    for arg in sys.argv[1:]:
        title, path = arg.rsplit("=", 1)
        print(f"{title}\n\n{table(path)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
