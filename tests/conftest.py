"""Test-suite set-up: one BLAS thread (see uav_fdi.threads), before any test module imports numpy; the
design cache (uav_fdi.design_cache) in a folder of this session, so that a run neither reads nor fills the
user's cache and starts cold like CI (worker processes inherit the variable and share the folder)."""

import os
import tempfile

from uav_fdi.threads import limit_blas_threads

limit_blas_threads()

if "UAV_FDI_CACHE_DIR" not in os.environ or os.environ.get("UAV_FDI_TEST_OWN_CACHE") != "1":
    _CACHE = tempfile.TemporaryDirectory(prefix="uav-fdi-test-cache-")
    os.environ["UAV_FDI_CACHE_DIR"] = _CACHE.name
    os.environ["UAV_FDI_TEST_OWN_CACHE"] = "1"

#: The slowest test files (their module fixtures fly dozens of flights) are collected first: with
#: pytest-xdist (``--dist loadfile``) each then starts at once on a worker of its own instead of ending
#: the run on one worker while the others idle.
_FIRST = ("test_isolation_table.py", "test_smo_uav.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(_FIRST)))  # stable: the rest keep their order
