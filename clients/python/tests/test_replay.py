"""Record now, replay later: a disk run with the scaling law logs its collisions; two of them
are answered again with SPH through the service, equal to `collide encounter`'s answers for
the same records and settings, and compared with the fast path."""

import json
import math
import os
import subprocess

import pytest

pytest.importorskip("rebound")

from collide_client import Client, replay  # noqa: E402
from collide_client.local import find_binary  # noqa: E402
from collide_client.rebound import Resolver  # noqa: E402
from conftest import REPO, wet_disk  # noqa: E402

PARTICLES = 300
END_TIME_FACTOR = 1.0


def test_two_logged_collisions_replayed_with_sph_equal_collide_encounter(url, tmp_path):
    sim, water = wet_disk(seed=2, n=40, inflation=30.0, e_max=0.1)
    log = str(tmp_path / "collisions.jsonl")
    resolver = Resolver(Client(url), inflation=30.0, water=water, log=log)
    resolver.install(sim)
    resolver.integrate(sim, 100 * 2 * math.pi)
    entries = replay.load_log(log)[:2]
    assert len(entries) == 2
    assert entries == json.loads(json.dumps(resolver.log[:2])), "the log file holds what the resolver kept"

    client = Client(url)
    batch = replay.submit(client, entries, run={"particles": PARTICLES, "end_time_factor": END_TIME_FACTOR}, campaign="replay-test")
    client.wait(batch, progress=False, timeout=600)
    sph = client.results(batch)
    assert all(r is not None and r.model == "sph" for r in sph), [a["status"] for a in client.answers(batch=batch)]

    records = tmp_path / "records.json"
    records.write_text(json.dumps([e["record"] for e in entries]))
    binary = os.environ.get("COLLIDE_BIN") or find_binary(os.path.join(REPO, "target", "release", "collide"))
    out = subprocess.run([binary, "encounter", str(records), "--model", "sph", "--particles", str(PARTICLES),
                          "--end-time-factor", str(END_TIME_FACTOR), "--threads", "1"], capture_output=True, text=True, check=True)
    cli = [json.loads(line) for line in out.stdout.splitlines()]
    for served, printed in zip(sph, cli):
        assert served.json["bodies"] == printed["bodies"], "the service's SPH answer is collide encounter's"
        assert served.json["debris"] == printed["debris"]

    rows = replay.compare(entries, sph)
    assert [r["fast_class"] for r in rows] == [e["summary"]["outcome_class"] for e in entries]
    assert [r["sph_class"] for r in rows] == [r.outcome_class for r in sph]
    text = replay.table(rows)
    assert len([line for line in text.splitlines() if line.startswith("| ")]) == 1 + 2, "a header and two rows"
    assert "outcome class agrees in" in text
    a = replay.aggregate(rows)
    assert a["collisions"] == 2 and 0.0 <= a["class_agreement"] <= 1.0
