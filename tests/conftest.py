"""Shared pytest set-up.

Under CI (``CI`` set, as ``.ci/run`` is invoked) hypothesis runs derandomized: the same examples
every run, so a red CI always means a change broke something, never an unlucky draw. Locally the
examples stay random, which is how new counterexamples are found.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
