"""System identification of fixed-wing aerodynamics from flight logs (``fwctl sysid``).

Public API: :func:`sysid.identify.identify` (log path, FlightLog or IdentificationData + base
aircraft → :class:`sysid.identify.SysidResult`), :class:`sysid.identify.SysidOptions`,
:func:`sysid.data.load_identification_data`, :func:`sysid.regression.equation_error`,
:func:`sysid.output_error.refine`, :func:`sysid.report.report_data` (for
:func:`fwctl.io.sysid_report.write_sysid_report`) / ``write_plots`` and the
synthetic validation flights of :mod:`sysid.synthetic`.
"""
