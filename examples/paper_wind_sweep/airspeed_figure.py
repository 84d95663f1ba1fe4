"""Airspeed tracking with vs without wind adjustment (the seed's airspeed-tracking figure).

Usage: python airspeed_figure.py OUT.png LABEL=FLIGHT.mcap [LABEL=FLIGHT.mcap ...]

One panel per flight, sharing the axes: the flown airspeed V_a (m/s) against the reference
V_a,ref over flight time (s). Uses only fwctl's public library.
"""

from __future__ import annotations

import argparse

from fwctl.report.plots import plot_airspeed_comparison
from fwctl.io.flight_artifact import load_flight


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", help="PNG file to write")
    parser.add_argument("flights", nargs="+", metavar="LABEL=FLIGHT.mcap",
                        help="panel title and fwctl sim MCAP, top panel first")
    args = parser.parse_args()
    labels, flights = [], []
    for item in args.flights:
        label, sep, path = item.partition("=")
        if not sep or not label or not path:
            parser.error(f"expected LABEL=FLIGHT.mcap, got {item!r}")
        labels.append(label)
        flights.append(load_flight(path, name=label))
    fig = plot_airspeed_comparison(flights, labels)
    fig.savefig(args.output, dpi=110)


if __name__ == "__main__":
    main()
