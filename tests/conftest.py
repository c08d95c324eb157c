import numpy as np
import pytest

from srl_planner import Arm


@pytest.fixture(scope="session")
def arm() -> Arm:
    return Arm.default()


@pytest.fixture(scope="session")
def wearer(arm):
    from srl_planner.model.wearer import Wearer

    return Wearer(arm)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


def random_in_range(arm: Arm, rng: np.random.Generator, n: int) -> np.ndarray:
    """n configurations drawn uniformly inside the joint ranges [rad]."""
    return rng.uniform(np.asarray(arm.lower), np.asarray(arm.upper), size=(n, 2))
