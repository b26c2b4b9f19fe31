"""Shared pytest configuration: hypothesis profiles.

``fast`` (default) keeps the default run short; ``deep`` is for ``-m deep`` runs:
``HYPOTHESIS_PROFILE=deep pytest -m deep``.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "fast", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "deep", max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fast"))


def pytest_configure(config):
    """The suite gets its own on-disk cache (``gaitopt.cache``), deleted at the end, unless
    ``GAITOPT_CACHE_DIR`` is set: tests neither read entries an earlier code version wrote nor
    leave entries in the user's cache."""
    import tempfile

    if "GAITOPT_CACHE_DIR" not in os.environ:
        d = tempfile.mkdtemp(prefix="gaitopt-test-cache-")
        os.environ["GAITOPT_CACHE_DIR"] = d
        config._gaitopt_cache_dir = d


def pytest_unconfigure(config):
    import shutil

    d = getattr(config, "_gaitopt_cache_dir", None)
    if d:
        shutil.rmtree(d, ignore_errors=True)
