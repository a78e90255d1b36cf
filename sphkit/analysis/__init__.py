"""Analysis: metrics of a run against reference data and analytic solutions."""
