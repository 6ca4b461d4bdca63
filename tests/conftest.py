"""Test-suite settings.

Hypothesis runs derandomized by default so that CI sees the same examples on every run (a
red CI must mean a real regression, not an unlucky draw). For exploratory runs with fresh
examples: ``pytest --hypothesis-profile=explore``.
"""

from hypothesis import settings

settings.register_profile("default", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=300)
settings.load_profile("default")
