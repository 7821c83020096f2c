"""The hypothesis budgets: one property test body serves the fast default run and the long run."""

from __future__ import annotations

from conftest import SLOW_FACTOR, budget
from hypothesis import settings


def test_the_slow_profile_scales_every_budget_and_drops_the_fixed_seed():
    current = settings.default
    try:
        settings.load_profile("slow")
        long = budget(40, derandomize=True, database=None)
        assert long.max_examples == 40 * SLOW_FACTOR and not long.derandomize
    finally:
        settings.register_profile("restored", current)
        settings.load_profile("restored")
    fast = budget(40, derandomize=True, database=None)
    assert fast.max_examples == 40 and fast.derandomize and fast.deadline is None
