"""Fault diagnosis: residuals of the two UIDFOs, signature tables, isolation logic, calibration."""
