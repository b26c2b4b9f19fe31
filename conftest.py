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
