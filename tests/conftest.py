import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, max_examples=200, deadline=None)
settings.load_profile("ci")


@pytest.fixture(scope="session")
def paper():
    from gantrylab import CraneParams

    return CraneParams.preset("paper")


@pytest.fixture(scope="session")
def free_model(paper):
    from gantrylab import crane_model

    return crane_model(paper, "free")


@pytest.fixture(scope="session")
def forced_model(paper):
    from gantrylab import crane_model

    return crane_model(paper, "forced")
