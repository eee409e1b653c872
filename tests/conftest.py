"""Shared pytest set-up.

Under CI (``CI`` set, as ``.ci/run`` is invoked) hypothesis runs derandomized: the same examples
every run, so a red CI always means a change broke something, never an unlucky draw. Locally the
examples stay random, which is how new counterexamples are found.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


class BakedController:
    """``controller`` seen through the plain protocol only (no parametric step): the simulator
    flies its ``step_function``, numbers baked in -- the second method the parametric flights
    (gains as runtime inputs) are checked against."""

    def __init__(self, controller) -> None:
        self.c = controller
        self.name, self.rate, self.n_state = controller.name, controller.rate, controller.n_state

    def step_function(self):
        return self.c.step_function()

    def initial_state(self, y0, r0):
        return self.c.initial_state(y0, r0)


@pytest.fixture
def baked():
    """:class:`BakedController`: wrap a controller so that it flies without its parametric
    step."""
    return BakedController
