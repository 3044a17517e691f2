"""Shared fixtures. Tests import the installed package (make test runs them from tests/).

``make test`` runs the suite on two pytest-xdist workers (``-n 2 --dist loadgroup``). Each test module is one
group, so a module's fixtures (an evaluation, a generated log) are built once, on one worker. The modules that start
Ray (a local instance, a two-node cluster, Tune, RLlib) share one group: they run one after another on one worker and
never start two Ray instances side by side."""

import numpy as np
import pytest

RAY_MODULES = {"test_fleet", "test_jobs", "test_jobs_cluster", "test_train_ray"}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """One xdist group per module (the Ray modules share one); before xdist reads the groups."""
    for item in items:
        mod = item.module.__name__.rsplit(".", 1)[-1] if item.module is not None else item.nodeid.split("::")[0]
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group("ray" if mod in RAY_MODULES else mod))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
