"""The client against a real service: batches in record order, errors with their paths,
unknown keys as warnings (raised under strict=True), evaluate, statistics, CSV."""

import csv
import io
import math

import pytest

from collide_client import Body, Client, CollideError, Record, UnknownKeyWarning
from conftest import collision, miss


def test_results_come_back_in_record_order_with_none_for_a_miss(client):
    records = [collision(), miss(), collision(t=7.0), collision()]
    batch = client.submit(records, run={"model": "scaling-law"}, campaign="client-order")
    assert client.last_batch.record_jobs[3] == client.last_batch.record_jobs[0]
    done = client.wait(batch, progress=False, timeout=60)
    assert done["counts"]["done"] == 2 and done["counts"]["no_contact"] == 1
    results = client.results(batch)
    assert len(results) == len(records)
    assert results[1] is None, "the miss has no result: its bodies go on unchanged"
    assert results[3].json == results[0].json, "the duplicate repeats its first's answer"
    for r, rec in zip([results[0], results[2]], [records[0], records[2]]):
        m_in = sum(b["m"] for b in rec["bodies"])
        m_out = sum(b.m for b in r.bodies) + (r.debris.m if r.debris else 0.0)
        assert math.isclose(m_out, m_in, rel_tol=1e-12)
        w_in = sum(b["m"] * b.get("water_mass_fraction", 0.0) for b in rec["bodies"])
        w_out = sum(b.water_mass_si for b in r.bodies) + (r.debris.water_mass_si if r.debris else 0.0)
        assert math.isclose(w_out, w_in, rel_tol=1e-12)
        assert r.outcome_class in {"merger", "partial_accretion", "hit_and_run", "erosion", "catastrophic_disruption"}
    stats = client.statistics(batch=batch)
    assert stats["results"] == 2, "the statistics count the two answered jobs (the duplicate runs once)"
    assert stats["outcomes"] == {"no_contact": 1, results[0].outcome_class: 2}
    rows = list(csv.DictReader(io.StringIO(client.results_csv(batch=batch))))
    assert [int(r["index"]) for r in rows] == [0, 1, 2, 3]
    assert [r["status"] for r in rows] == ["done", "no_contact", "done", "done"]
    assert float(rows[0]["largest_fraction"]) == results[0].largest_fraction


def test_an_invalid_record_raises_with_every_path_and_nothing_is_stored(client):
    bad = collision()
    del bad["bodies"][0]["m"]
    bad["bodies"][1]["v"] = [1.0, "fast", 0.0]
    with pytest.raises(CollideError) as e:
        client.submit([collision(), bad], run={"model": "scaling-law"}, campaign="client-invalid")
    assert e.value.status == 422 and e.value.code == "invalid_records"
    paths = {(x.index, x.path) for x in e.value.errors}
    assert (1, "/bodies/0/m") in paths and (1, "/bodies/1/v") in paths, e.value.errors
    assert client.answers(campaign="client-invalid") == []


def test_a_misspelt_key_is_a_warning_and_raised_under_strict(url):
    typo = collision()
    typo["bodies"][0]["water_fraction"] = 0.2  # the schema's key is water_mass_fraction
    lenient = Client(url)
    lenient.submit([typo], run={"model": "scaling-law"})
    assert any("water_fraction" in w and "unknown key" in w for w in lenient.last_batch.warnings)
    assert any("water_fraction" in w["path"] for w in lenient.evaluate(typo).result.warnings)
    strict = Client(url, strict=True)
    with pytest.raises(UnknownKeyWarning) as e:
        strict.submit([typo], run={"model": "scaling-law"})
    assert "water_fraction" in str(e.value)
    with pytest.raises(UnknownKeyWarning):
        strict.evaluate(typo)
    strict.evaluate(collision())  # a clean record passes under strict


def test_typed_records_serialise_to_the_schemas_keys(client):
    rec = Record(bodies=[Body(m=3.4e19, r=150e3, x=(0, 0, 0), v=(0, 0, 0), name="a", water_mass_fraction=0.3),
                         Body(m=9.5e18, r=100e3, x=(249e3, 0, 0), v=(-300, 0, 0), name="b")],
                 units={"length": "m", "time": "s", "mass": "kg"})
    assert rec.to_json() == collision()
    e = client.evaluate(rec)
    assert e.contact and e.result.model == "scaling-law"
    assert e.result.json == client.evaluate(collision()).result.json
    assert client.evaluate(miss()).status == "no_contact"


def test_a_wrong_token_raises_unauthorized():
    from collide_client.local import LocalServer
    import os
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        token = os.path.join(d, "token")
        with open(token, "w") as f:
            f.write("s3cret-token-of-the-test\n")
        from conftest import REPO
        binary = os.environ.get("COLLIDE_BIN") or os.path.join(REPO, "target", "release", "collide")
        with LocalServer(binary, args=["--token-file", token]) as u:
            with pytest.raises(CollideError) as e:
                Client(u, token="wrong").submit([collision()], run={"model": "scaling-law"})
            assert e.value.status == 401
            assert Client(u, token="s3cret-token-of-the-test").submit([collision()], run={"model": "scaling-law"})


def test_a_kept_sph_jobs_files_are_listed_and_downloaded(client, tmp_path):
    batch = client.submit([collision(t=11.0)], run={"particles": 300, "end_time_factor": 1.0, "keep_outputs": True})
    client.wait(batch, progress=False, timeout=300)
    job = client.last_batch.record_jobs[0]
    files = {f["name"]: f["bytes"] for f in client.files(job)}
    assert "result.json" in files and "snapshots.pvd" in files and "damage_000.png" in files, files
    path = client.download(job, "damage_000.png", str(tmp_path / "d.png"))
    data = open(path, "rb").read()
    assert len(data) == files["damage_000.png"] and data[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(CollideError) as e:
        client.download(job, "../collide.db", str(tmp_path / "x"))
    assert e.value.status == 400
    client.submit([collision(t=12.0)], run={"model": "scaling-law"})
    assert client.files(client.last_batch.record_jobs[0]) == [], "a job that kept nothing lists nothing"


def test_a_bad_run_setting_raises_with_its_pointer(client):
    with pytest.raises(CollideError) as e:
        client.submit([collision()], run={"particles": "many"})
    assert (e.value.status, e.value.code, e.value.path) == (422, "invalid_body", "/run/particles")
