import pytest

from paddlecatch.configure import build_system


@pytest.fixture(scope="session")
def system():
    """The default catch system (ideal profile)."""
    return build_system()


@pytest.fixture(scope="session")
def panda_system():
    """The catch system with Franka's limits enforced."""
    return build_system("panda")
