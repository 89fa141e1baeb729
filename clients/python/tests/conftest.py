"""A real ``collide serve`` for the whole test session (``$COLLIDE_BIN`` or
``target/release/collide`` of the checkout), and a REBOUND disk of wet planetesimals."""

import os

import pytest

from collide_client import Client
from collide_client.local import LocalServer

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


@pytest.fixture(scope="session")
def url():
    binary = os.environ.get("COLLIDE_BIN") or os.path.join(REPO, "target", "release", "collide")
    with LocalServer(binary, workers=2, threads_per_job=1) as u:
        yield u


@pytest.fixture
def client(url):
    return Client(url)


def collision(**overrides):
    """Two planetesimals touching head-on at 300 m/s, in SI (the Rust tests' pair)."""
    record = {"record_type": "collision", "units": {"length": "m", "time": "s", "mass": "kg"},
              "bodies": [{"name": "a", "m": 3.4e19, "r": 150e3, "x": [0, 0, 0], "v": [0, 0, 0],
                          "water_mass_fraction": 0.3},
                         {"name": "b", "m": 9.5e18, "r": 100e3, "x": [249e3, 0, 0], "v": [-300, 0, 0]}]}
    record.update(overrides)
    return record


def miss():
    """The same pair 2000 km apart passing at 2 km/s, 80° off the line of centres: a flyby
    whose pericentre is far above the radii (the Rust tests' flyby)."""
    return {"record_type": "encounter", "t": 5, "units": {"length": "m", "time": "s", "mass": "kg"},
            "bodies": [{"name": "a", "m": 3.4e19, "r": 150e3, "x": [0, 0, 0], "v": [0, 0, 0]},
                       {"name": "b", "m": 9.5e18, "r": 100e3, "x": [2e6, 0, 0], "v": [-347.3, 1969.6, 0]}]}


def wet_disk(seed=2, n=40, inflation=30.0, e_max=0.1):
    """The disk of ``examples/rebound_disk.py`` (a star and ``n`` wet planetesimals between
    0.98 and 1.02 au, radii inflated ``inflation`` times; in au, yr2pi, msun)."""
    import sys

    sys.path.insert(0, os.path.join(REPO, "examples"))
    from rebound_disk import wet_disk as disk

    return disk(n=n, inflation=inflation, seed=seed, e_max=e_max)
