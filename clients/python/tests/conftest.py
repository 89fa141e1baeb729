"""A real ``collide serve`` for the whole test session (``$COLLIDE_BIN`` or
``target/release/collide`` of the checkout), and a REBOUND disk of wet planetesimals."""

import math
import os
import random

import pytest

from collide_client import Client
from collide_client.local import LocalServer

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
MSUN_KG = 1.98841e30
AU_M = 1.495978707e11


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
    """A star and ``n`` planetesimals of 10^21.5–10^22.5 kg (bulk density 2000 kg/m³) between
    0.98 and 1.02 au, eccentricities up to ``e_max``, radii inflated ``inflation`` times, water
    mass fractions 0, 0.1 or 0.3; in (au, yr2pi, msun), centre of mass at rest."""
    import rebound

    rng = random.Random(seed)
    sim = rebound.Simulation()
    sim.units = ("au", "yr2pi", "msun")
    sim.add(m=1.0, r=0.005, name="star")
    water = {"star": 0.0}
    for k in range(n):
        m_kg = 10 ** rng.uniform(21.5, 22.5)
        r_m = (3 * m_kg / (4 * math.pi * 2000.0)) ** (1 / 3)
        sim.add(m=m_kg / MSUN_KG, a=rng.uniform(0.98, 1.02), e=rng.uniform(0, e_max), inc=rng.uniform(0, 0.002),
                Omega=rng.uniform(0, 2 * math.pi), omega=rng.uniform(0, 2 * math.pi), f=rng.uniform(0, 2 * math.pi),
                r=inflation * r_m / AU_M, primary=sim.particles[0], name=f"pl{k}")
        water[f"pl{k}"] = rng.choice([0.0, 0.1, 0.3])
    sim.move_to_com()
    sim.integrator = "ias15"
    sim.collision = "direct"
    return sim, water
