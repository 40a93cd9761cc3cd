"""Offline analysis of recorded runs: Table-3 metrics, reports and plots."""
