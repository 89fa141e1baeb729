"""A kept SPH job's snapshots as a scientist opens them: meshio reads the VTU files, whose
field data carries the time (the `.pvd`'s) and the material and body names behind the codes,
and whose particles carry their fragment and aggregate, the largest aggregate at the last
output being the result's largest body."""

import re

import pytest

meshio = pytest.importorskip("meshio")

from conftest import collision  # noqa: E402


def test_kept_snapshots_hold_time_names_fragments_and_aggregates(client, tmp_path):
    batch = client.submit([collision(t=21.0)], run={"particles": 300, "end_time_factor": 1.0, "keep_outputs": True})
    client.wait(batch, progress=False, timeout=300)
    job = client.last_batch.record_jobs[0]
    names = sorted(f["name"] for f in client.files(job) if f["name"].endswith(".vtu"))
    pvd = open(client.download(job, "snapshots.pvd", str(tmp_path / "s.pvd"))).read()
    times = {f: float(t) for t, f in re.findall(r'timestep="([^"]+)" part="0" file="([^"]+)"', pvd)}
    assert sorted(times) == names
    result = client.results(batch)[0]
    for name in names:
        mesh = meshio.read(client.download(job, name, str(tmp_path / name)))
        assert mesh.field_data["TimeValue"][0] == pytest.approx(times[name], rel=1e-12)
        materials = {k.split(":", 1)[1]: int(v[0]) for k, v in mesh.field_data.items() if k.startswith("material:")}
        bodies = {k.split(":", 1)[1]: int(v[0]) for k, v in mesh.field_data.items() if k.startswith("body:")}
        assert "basalt" in materials and len(bodies) == 2, (materials, bodies)
        point = mesh.point_data
        assert set(point["material"].ravel()) <= set(materials.values())
        assert set(point["body"].ravel()) <= set(bodies.values())
        for key in ("fragment", "aggregate", "damage", "density", "pressure"):
            assert point[key].shape == (len(mesh.points),) or point[key].shape == (len(mesh.points), 1), key
        assert point["aggregate"].min() == 0 and point["fragment"].min() == 0
    # The last output is the end of the run: its largest aggregate is the result's largest body,
    # particle for particle (the SPH masses, before the result rescales each body's to the
    # record's), and holds the measured M_lr/M_tot.
    last = meshio.read(str(tmp_path / names[-1]))
    assert last.field_data["TimeValue"][0] == pytest.approx(result["run"]["end_time_SI"], rel=1e-12)
    mass = last.point_data["mass"].ravel()
    in_largest = last.point_data["aggregate"].ravel() == 0
    largest = result["statistics"]["sph"]["aggregates"]["damage_aware"]["largest"][0]
    assert in_largest.sum() == largest["particles"]
    assert mass[in_largest].sum() == pytest.approx(largest["mass"], rel=1e-12)
    measured = result["statistics"]["sph"]["outcome"]["measured"]["damage_aware"]
    assert mass[in_largest].sum() / mass.sum() == pytest.approx(measured["largest_fraction"], rel=1e-12)
