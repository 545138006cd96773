"""Test-suite set-up: one BLAS thread (see uav_fdi.threads), before any test module imports numpy."""

from uav_fdi.threads import limit_blas_threads

limit_blas_threads()
