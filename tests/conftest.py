import pytest

from paddlecatch.configure import build_system


@pytest.fixture(scope="session")
def system():
    """The default catch system (ideal profile)."""
    return build_system()
