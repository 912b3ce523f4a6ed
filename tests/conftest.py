"""Settings for every test module.

Hypothesis runs derandomised and without its example database, so that every
property test, like every other random test, draws the same examples on every
run (a failure is reproducible from the code alone).
"""

from hypothesis import settings

settings.register_profile("ffid", derandomize=True, database=None)
settings.load_profile("ffid")
