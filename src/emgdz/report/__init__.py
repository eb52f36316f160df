"""The report wing: ``report.md`` / ``report.html`` of a run, one section module per
experiment.

:mod:`~emgdz.report.markdown` holds the building blocks (claims, formatters, the
:class:`~emgdz.report.markdown.Section` type), :mod:`~emgdz.report.writer` the page, and
:mod:`~emgdz.report.guarantee`, :mod:`~emgdz.report.assistance`,
:mod:`~emgdz.report.thresholds`, :mod:`~emgdz.report.validate`,
:mod:`~emgdz.report.calibration` and :mod:`~emgdz.report.robustness` one section each
(``SECTION``). Which sections a run's report has is said by its experiment's entry in
:data:`emgdz.evaluate.EXPERIMENTS`; nothing is registered by importing a module.
"""
