"""Sweeps: on a local two-worker Dask cluster the cases equal the same cases run one by
one; the cache is shared and content-addressed; a failed case is a row; the manifest
route (`flexmb sweep MANIFEST.csv --index N`, the Slurm array) gives the same rows; the
satellite's ground test deploys more slowly on a longer cable (the paper's Fig. 12)."""

import json

import numpy as np
import pytest
from distributed import Client, LocalCluster

import flexmb
from flexmb import satellite
from flexmb.sweep import _flatten, collect, run_serial
from conftest import FIXTURES, run_cli

VOLATILE = {"case_wall_s", "run_wall_s", "wall_s", "reused", "dir"}


def same_rows(a, b):
    """The rows equal but for their times, their folders and whether they were reused."""
    strip = lambda rows: [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]  # noqa: E731
    return strip(a) == strip(b)


@pytest.fixture(scope="module")
def client():
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_pendulum_sweep_on_two_workers_equals_the_cases_one_by_one(client, tmp_path):
    base = FIXTURES / "scenes" / "pendulum.toml"
    params = {"body.rod.mass": [1.0, 2.0, 3.0], "force.0.damping": [0.02, 0.2]}
    dist = flexmb.sweep(base, params, client=client, cache=tmp_path / "a", progress=False)
    serial = run_serial(base, params, cache=tmp_path / "b")
    assert len(dist.rows) == 6 and not dist.failed
    assert same_rows(dist.rows, serial.rows)
    # Rows in the grid's order, parameters first.
    assert [(r["body.rod.mass"], r["force.0.damping"]) for r in dist.rows] == [
        (m, c) for m in (1.0, 2.0, 3.0) for c in (0.02, 0.2)]
    # The row summarises the run's own columns (results.csv keeps 13 digits).
    r = flexmb.read_results(dist.rows[0]["dir"])
    peak = np.max(np.sqrt(r["pivot.fx"] ** 2 + r["pivot.fy"] ** 2 + r["pivot.fz"] ** 2))
    assert abs(dist.rows[0]["peak_force.pivot"] / peak - 1) < 1e-11
    # A second sweep over the same cache runs nothing again.
    again = flexmb.sweep(base, params, client=client, cache=tmp_path / "a", progress=False)
    assert all(r["reused"] for r in again.rows)
    assert same_rows(again.rows, dist.rows)
    assert dist.table.shape[0] == 6
    assert list(dist.table.columns[:3]) == ["body.rod.mass", "force.0.damping", "status"]


def test_one_scene_is_one_case_and_one_key(client, tmp_path):
    # Two values that make the same scene (2.0 and numpy's 2.0) are one task on the
    # cluster and two rows; a modal path spelt with ".." is the same file and the same key.
    base = FIXTURES / "scenes" / "pendulum.toml"
    res = flexmb.sweep(base, {"body.rod.mass": [2.0, np.float64(2.0), 3.0]}, client=client, cache=tmp_path,
                       progress=False)
    assert [r["status"] for r in res.rows] == ["ok"] * 3
    assert res.rows[0]["key"] == res.rows[1]["key"] != res.rows[2]["key"]
    assert len(list((tmp_path / "runs").glob("case-*"))) == 2
    d = flexmb.Scene.from_file(FIXTURES / "flexible" / "pendulum.toml").to_dict()
    flexmb.reduce(FIXTURES / "flexible" / "panel.body.toml", out=tmp_path / "m" / "panel.modal")
    a = flexmb.Scene.from_dict({**d, "body": [{**d["body"][0], "modal": "panel.modal"}]}, tmp_path / "m")
    b = flexmb.Scene.from_dict({**d, "body": [{**d["body"][0], "modal": "../m/panel.modal"}]}, tmp_path / "m")
    assert a.case_key() == b.case_key()
    assert a.resolved().to_dict()["body"][0]["modal"] == str(tmp_path / "m" / "panel.modal")


def test_a_failed_case_is_a_row_with_its_error_and_the_others_go_on(client, tmp_path):
    base = FIXTURES / "scenes" / "pendulum.toml"
    res = flexmb.sweep(base, cases=[{"body.rod.mass": 2.0}, {"body.rod.mass": -1.0},
                                    {"joint.elbow.axis": [1, 0, 0]}, {"body.rod.mass": 4.0}],
                       client=client, cache=tmp_path, progress=False)
    assert [r["status"] for r in res.rows] == ["ok", "failed", "failed", "ok"]
    assert "mass" in res.rows[1]["error"]
    assert 'has no element "elbow"' in res.rows[2]["error"]


def test_the_manifest_route_gives_the_same_rows(cli, client, tmp_path):
    base = FIXTURES / "scenes" / "pendulum.toml"
    params = {"body.rod.mass": [1.5, 2.5], "simulation.integrator": ["dopri5", "sdirk2"]}
    manifest = flexmb.write_manifest(base, params, tmp_path / "m" / "manifest.csv")
    for i in range(4):
        out = run_cli(cli, "sweep", manifest, "--index", str(i), "--json")
        assert out.returncode == 0, out.stderr
    by_cli = collect(tmp_path / "m" / "cache")
    by_dask = flexmb.sweep(base, params, client=client, cache=tmp_path / "d", progress=False)
    key = lambda r: r["key"]  # noqa: E731
    a = sorted(by_cli.rows, key=key)
    b = sorted(by_dask.rows, key=key)
    assert [r["key"] for r in a] == [r["key"] for r in b]
    # The same cases: every number of the rows equal (the CLI's rows report the values
    # under their names, as @-labels).
    for x, y in zip(a, b):
        for k in y:
            if k not in VOLATILE | {"status"}:
                assert x[k] == y[k], k
    bad = run_cli(cli, "sweep", manifest, "--index", "9")
    assert bad.returncode == 1 and "the manifest has 4 cases" in bad.stderr


def test_ground_test_cable_length_sweep_on_two_workers(client, satellite_coarse, tmp_path):
    # The paper's Fig. 12: the ground test with the panels hung on longer cables deploys
    # more slowly. Each cable's anchor is above its body's deployed position, so while the
    # body is away from it the cable pulls it on towards deployment with the pendulum's
    # horizontal force, about m g x / L: weaker on a longer cable. Coarse panel mesh, 4
    # normal modes.
    modal = satellite.panel(tmp_path / "work", 4, config=satellite_coarse)
    lengths = [472.44, 590.55, 708.66]  # 12, 15, 18 m in inches

    def ground(cable_length):
        return satellite.ground_test(cable_length, modal, end_time=4.0, config=satellite_coarse)

    dist = flexmb.sweep(ground, {"cable_length": lengths}, client=client, cache=tmp_path / "c", progress=False)
    assert not dist.failed, dist.failed
    serial = run_serial(ground, {"cable_length": lengths}, cache=tmp_path / "s")
    assert same_rows(dist.rows, serial.rows)
    # Every latch fires, later on the longer cable: the yoke's (h00), panel 2's (h20) and
    # panel 1's (h10), both wings.
    for joint in ["h00_a", "h10_a", "h20_a", "h00_b", "h10_b", "h20_b"]:
        t = [r[f"latch_time.{joint}"] for r in dist.rows]
        assert all(np.isfinite(t)) and t[0] < t[1] < t[2], (joint, t)
    assert [r["cable_length"] for r in dist.rows] == lengths


def test_the_cable_sweep_example_runs_and_plots(satellite_coarse, tmp_path):
    # examples/cable_sweep.py as a user runs it (quick variant, the coarse panel).
    import subprocess
    import sys

    from conftest import ROOT

    out = subprocess.run([sys.executable, ROOT / "examples" / "cable_sweep.py", "--quick", "--out", tmp_path,
                          "--config", satellite_coarse], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "cable_sweep.png").read_bytes()[1:4] == b"PNG"
    # The table it prints: one ok row per cable length, 12, 15 and 18 m.
    rows = [line.split() for line in out.stdout.splitlines() if line.split()[1:2] == ["ok"]]
    assert [float(r[0]) for r in rows] == [12.0, 15.0, 18.0]


def test_procedure_sweep_over_procedure_file_values(cli, client, tmp_path):
    # A sweep of the boom's whole procedure over its normal-mode count and static-mode
    # threshold: on Dask, one by one and through the manifest route the same rows.
    proc = FIXTURES / "boom" / "boom.procedure.toml"
    # (Threshold 0.5, static modes Z and RX only, fails in the convergence run for every
    # mode count tried, 3 to 8: at a near-singular constraint Jacobian of the coaxial
    # hinge pair, or when the boom then deforms by more than its size. An mbd hard case,
    # open; the sweep uses 0.4.)
    params = {"flexible.normal_modes": [3, 6], "thresholds.static_threshold": [0.1, 0.4]}
    dist = flexmb.sweep(proc, params, kind="procedure", client=client, cache=tmp_path / "d", progress=False)
    assert not dist.failed, dist.failed
    serial = run_serial(proc, params, kind="procedure", cache=tmp_path / "s")
    assert same_rows(dist.rows, serial.rows)
    r = dist.rows[0]
    assert r["flexible.normal_modes"] == 3 and r["picked_modes"] <= 3
    assert "deploy.latch_time.h0" in r and "deploy.peak_force.h0+h1" in r
    # A higher threshold chooses no more static-mode components than a lower one.
    by = {(x["flexible.normal_modes"], x["thresholds.static_threshold"]): x for x in dist.rows}
    for n in (3, 6):
        assert len(by[(n, 0.4)]["static_components"].split()) <= len(by[(n, 0.1)]["static_components"].split())
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "manifest.csv").write_text(
        f"procedure,flexible.normal_modes,thresholds.static_threshold\n{proc},3,0.1\n")
    out = run_cli(cli, "sweep", tmp_path / "m" / "manifest.csv", "--index", "0", "--json")
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout)
    flat = _flatten({**row, "status": "ok"})
    for k, v in dist.rows[0].items():
        if k not in VOLATILE | {"status"}:
            assert flat[k] == v, k
    with pytest.raises(flexmb.FlexmbError, match="procedure file"):
        flexmb.sweep(lambda: None, {"a": [1]}, kind="procedure", client=client, cache=tmp_path)
