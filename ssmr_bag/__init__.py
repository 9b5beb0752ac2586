"""Bags: the MCAP recorder (``ssmr_record``), the ``ssmr_bag`` command (info, report, plot,
recover), the MCAP writer and its recovery, and a synthetic publisher for tests."""
