import os
import tempfile

import pytest

# Compiled libraries go to a per-session cache, so tests never depend on (or pollute) the user's cache.
os.environ.setdefault("COOPSYM_CACHE", os.path.join(tempfile.gettempdir(), "coopsym-test-cache"))


@pytest.fixture(scope="session")
def thesis_model():
    from coopsym import derive_arm
    from coopsym.models.thesis import thesis_arm

    return derive_arm(thesis_arm(1))
