"""The link to a vehicle over MAVLink: ``fwctl fly`` (the NMPC flying a PX4 vehicle in offboard
mode) and ``fwctl sitl`` (a MAVLink test vehicle made from fwctl's plant). Layer 6: it uses the
simulator's controller block and plant (:mod:`fwctl.sim`) and writes flights through
:mod:`fwctl.io`; nothing below it knows of it."""
