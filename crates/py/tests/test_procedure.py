"""The paper's procedure from Python: a procedure file as `flexmb procedure` runs it, the
satellite pipeline's errors, the satellite's scenes."""

import json

import numpy as np
import pytest

import flexmb
from conftest import FIXTURES, run_cli


def test_procedure_file_runs_as_the_command_line_runs_it(cli, tmp_path):
    proc = FIXTURES / "boom" / "boom.procedure.toml"
    rep = flexmb.procedure(proc, out=tmp_path / "py")
    out = run_cli(cli, "procedure", proc, "--out", tmp_path / "cli")
    assert out.returncode == 0, out.stderr
    assert rep.markdown.startswith("# flexmb procedure report")
    assert "deploy_final" in rep.runs and "deploy_rigid" in rep.runs
    # Every run the same bytes as the command line's (the same code on the same inputs).
    for name in rep.runs:
        a = (tmp_path / "py" / "runs" / name / "results.csv").read_bytes()
        b = (tmp_path / "cli" / "runs" / name / "results.csv").read_bytes()
        assert a == b, name
    # Conservation law (the boom's README): no external force, so the free-floating hub
    # and boom keep zero total angular momentum. The final run is error-controlled sdirk2
    # at rtol 1e-4, so it holds to the integration error: 10 rtol of the hub's own
    # angular momentum (isotropic inertia 1 kg m^2), as xtask/tests/cli.rs bounds it.
    r = rep.run("deploy_final")
    hub = np.max(np.sqrt(r["hub.wx"] ** 2 + r["hub.wy"] ** 2 + r["hub.wz"] ** 2))
    h = np.max(np.sqrt(r["momentum.hx"] ** 2 + r["momentum.hy"] ** 2 + r["momentum.hz"] ** 2))
    assert hub > 0.1 and h < 1e-3 * hub, (h, hub)


def test_pipeline_errors_name_the_stage(satellite_coarse, tmp_path):
    # 3 s is too short for the orbit deployment: the rigid run says which latches fired.
    with pytest.raises(flexmb.FlexmbError, match=r'stage "rigid run": only 2 of 6 latches fired within 3 s'):
        flexmb.pipeline(tmp_path, modes=4, end_time=3.0, config=satellite_coarse)
    with pytest.raises(flexmb.FlexmbError, match="mesh"):
        flexmb.pipeline(tmp_path, mesh="fine", config=satellite_coarse)


def test_satellite_orbit_deployment_keeps_zero_momentum(satellite_coarse, tmp_path):
    # Free-floating, no external force: linear and angular momentum stay at their initial
    # zero (conservation law), to 1e-6 of the hinge torque (12 lbf in) times 1 s.
    modal = flexmb.satellite.panel(tmp_path, 2, config=satellite_coarse)
    scene = flexmb.satellite.orbit(modal, end_time=1.0, config=satellite_coarse)
    r = flexmb.simulate(scene)
    cols = [c for c in r.columns if c.startswith("momentum.")]
    assert cols
    for c in cols:
        assert np.max(np.abs(r[c])) < 1e-6 * 12.0, c
    with pytest.raises(flexmb.FlexmbError, match="cable_length"):
        flexmb.satellite.ground_test(-1.0, modal, config=satellite_coarse)
    flexmb.reduce(FIXTURES / "flexible" / "panel.body.toml", out=tmp_path / "p.modal")
    with pytest.raises(flexmb.FlexmbError, match="no interface R1"):
        flexmb.satellite.orbit(tmp_path / "p.modal", config=satellite_coarse)
    with pytest.raises(flexmb.FlexmbError, match="mesh"):
        flexmb.satellite.panel(tmp_path, 2, config=satellite_coarse, mesh="fine")
