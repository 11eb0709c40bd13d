"""Suite-wide test settings.

Hypothesis runs derandomised (the same examples on every run, so CI is
reproducible) and without wall-clock deadlines or the too-slow health check:
the 2-core CI machine may be loaded, and speed is measured by `make bench`,
never by tests.
"""

from hypothesis import HealthCheck, settings

settings.register_profile(
    "crowdscan",
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile("crowdscan")
