"""Shared test setup.

Hypothesis runs under the ``fast`` profile by default and under ``slow`` (many more examples)
when ``HYPOTHESIS_PROFILE=slow``; both are derandomised so CI is repeatable, and the seed is
printed in the header.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("fast", max_examples=25, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("slow", max_examples=400, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fast"))


def pytest_report_header(config):
    return f"hypothesis profile: {settings._current_profile}, derandomize=True (fixed seed)"
