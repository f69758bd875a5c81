"""modes and mbd from Python: a pendulum from a dict against its closed form, the same
results as the command line bit for bit, a reduced body as `flexmb modes` writes it,
errors, and Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import flexmb
from conftest import FIXTURES, run_cli


def pendulum(amplitude_deg=5.0, end_time=4.0):
    """A point-mass pendulum: 1.5 kg bob (inertia 1e-9) on a 0.8 m massless arm, released
    at rest `amplitude_deg` from the vertical, revolute about y."""
    a = np.radians(amplitude_deg)
    length = 0.8
    return {
        "units": "SI",
        "simulation": {"end_time": end_time, "output_step": 0.005, "integrator": "dopri5",
                       "rtol": 1e-10, "atol": 1e-12},
        "effects": {"gravity": [0.0, 0.0, -9.81]},
        "body": [{"name": "bob", "kind": "rigid", "mass": 1.5, "inertia": [1e-9, 1e-9, 1e-9],
                  "position": [length * np.sin(a), 0.0, -length * np.cos(a)]}],
        "joint": [{"name": "pivot", "kind": "revolute", "body1": "ground", "body2": "bob",
                   "point": [0.0, 0.0, 0.0], "axis": [0.0, 1.0, 0.0]}],
    }


def period(t, x):
    """The mean period from the upward zero crossings of x(t) (linear interpolation)."""
    i = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    return np.mean(np.diff(tc))


def test_a_pendulum_from_a_dict_has_the_closed_form_period():
    # Closed form of the simple pendulum: T = 2 pi sqrt(L/g) (1 + a^2/16 + 11 a^4/3072 + ...);
    # at 5 degrees the series' next term is below 1e-8 of T. Tolerance 1e-6 relative.
    r = flexmb.simulate(pendulum(5.0))
    a, length, g = np.radians(5.0), 0.8, 9.81
    t_ref = 2 * np.pi * np.sqrt(length / g) * (1 + a**2 / 16 + 11 * a**4 / 3072)
    t = r["time"]
    assert abs(period(t, r["bob.x"]) / t_ref - 1) < 1e-6
    # The pivot carries the bob's weight plus the centripetal load: at the bottom
    # m g (3 - 2 cos a) (energy conservation), within 1e-6 relative.
    peak = np.max(np.hypot(r["pivot.fx"], r["pivot.fz"]))
    assert abs(peak / (1.5 * g * (3 - 2 * np.cos(a))) - 1) < 1e-6
    # Structured array and DataFrame views of the same rows.
    assert r.array["bob.z"].tolist() == r["bob.z"].tolist()
    assert np.shares_memory(r.array, r.data)
    df = r.to_pandas()
    assert list(df.columns) == r.columns and len(df) == len(r) == 801
    assert r.summary["completed"] and r.summary["events"] == []


def test_simulate_equals_the_command_line_bit_for_bit(cli, tmp_path):
    scene = FIXTURES / "scenes" / "pendulum.toml"
    r = flexmb.simulate(scene, out=tmp_path / "py")
    out = run_cli(cli, "simulate", scene, "--out", tmp_path / "cli")
    assert out.returncode == 0, out.stderr
    a = (tmp_path / "py" / "results.csv").read_bytes()
    b = (tmp_path / "cli" / "results.csv").read_bytes()
    assert a == b
    sa = json.loads((tmp_path / "py" / "summary.json").read_text())
    sb = json.loads((tmp_path / "cli" / "summary.json").read_text())
    for s in (sa, sb):
        s.pop("wall_s")
        s.pop("effects_wall_s")
    assert sa == sb
    # And the values themselves: the CSV's 13 digits of every number in the array.
    back = flexmb.read_results(tmp_path / "cli")
    np.testing.assert_allclose(back.data, r.data, rtol=1e-12, atol=1e-300)


def test_a_flexible_body_reduced_in_python_is_the_file_flexmb_modes_writes(cli, tmp_path):
    body = FIXTURES / "flexible" / "panel.body.toml"
    b = flexmb.reduce(body, out=tmp_path / "py.modal")
    out = run_cli(cli, "modes", body, "--out", tmp_path / "cli.modal")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "py.modal").read_bytes() == (tmp_path / "cli.modal").read_bytes()
    back = flexmb.read_modal(tmp_path / "cli.modal")
    assert back.frequencies_hz.tolist() == b.frequencies_hz.tolist()
    s = json.loads(b.summary_json())
    assert len(s["modes"]) == len(b.frequencies_hz) == 7
    assert b.shapes.shape == (7, 55, 6)
    # The flexible pendulum on it, from the fixture scene with its modal path replaced.
    d = flexmb.Scene.from_file(FIXTURES / "flexible" / "pendulum.toml").to_dict()
    d["body"][0]["modal"] = "py.modal"
    d["simulation"]["end_time"] = 0.2
    r = flexmb.simulate(d, base_dir=tmp_path)
    assert r.summary["completed"] and "panel.q1" in r.columns


def test_errors_carry_the_command_lines_message(cli, tmp_path):
    bad = pendulum()
    bad["joint"][0]["body2"] = "nobody"
    with pytest.raises(flexmb.FlexmbError) as e:
        flexmb.simulate(bad)
    flexmb.Scene.from_dict(bad).to_file(os.fspath(tmp_path / "bad.toml"))
    out = run_cli(cli, "simulate", tmp_path / "bad.toml", "--out", tmp_path / "o")
    assert out.returncode == 1
    # The same message, but for the file label (a dict has none).
    msg = str(e.value).split(": ", 1)[1]
    assert msg in out.stderr and "nobody" in msg
    with pytest.raises(flexmb.FlexmbError, match=r'no key "nope"'):
        flexmb.Scene.from_dict(pendulum()).with_values({"simulation.nope.x": 1})
    with pytest.raises(flexmb.FlexmbError, match=r'has no element "elbow"'):
        flexmb.Scene.from_dict(pendulum()).with_values({"joint.elbow.axis": [1, 0, 0]})
    # Values are set in the order given: rename the joint, then reach it by its new name.
    s = flexmb.Scene.from_dict(pendulum()).with_values({"joint.pivot.name": "hinge", "joint.hinge.axis": [0, 1.0, 0]})
    assert s.to_dict()["joint"][0]["name"] == "hinge"
    # numpy values are their values; NaN is refused with a clear error.
    d = pendulum()
    d["body"][0]["mass"] = np.float64(2.5)
    d["body"][0]["position"] = np.array(d["body"][0]["position"])
    assert flexmb.Scene.from_dict(d).to_dict()["body"][0]["mass"] == 2.5
    d["body"][0]["mass"] = float("nan")
    with pytest.raises(flexmb.FlexmbError, match="finite"):
        flexmb.Scene.from_dict(d)
    with pytest.raises(flexmb.FlexmbError, match="finite"):
        flexmb.Scene.from_dict(pendulum()).with_values({"body.bob.mass": np.inf})


def test_ctrl_c_stops_a_long_simulation_with_keyboard_interrupt(tmp_path):
    # A child process simulates 10^4 s of pendulum at tight tolerances (minutes of work);
    # SIGINT after it has started must raise KeyboardInterrupt within a second or two.
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {os.fspath(os.path.dirname(__file__))!r})
        import flexmb
        from test_mbd import pendulum
        print("started", flush=True)
        t0 = time.time()
        try:
            flexmb.simulate(pendulum(30.0, end_time=1e4))
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", round(time.time() - t0, 2), flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "started"
    time.sleep(1.0)
    t = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    assert out.startswith("interrupted"), out
    assert time.time() - t < 5.0


def test_linearize_a_double_pendulum_from_a_dict_matches_the_closed_form_and_the_cli(cli, tmp_path):
    # Closed form of the double pendulum's small oscillations (point masses m1, m2, arms
    # l1, l2): w^2 = g [(m1+m2)(l1+l2) -+ sqrt((m1+m2)((m1+m2)(l1+l2)^2 - 4 m1 l1 l2))] / (2 m1 l1 l2).
    m1, m2, l1, l2, g = 1.5, 0.7, 0.8, 0.5, 9.81
    d = {
        "simulation": {"end_time": 1.0, "output_step": 0.01},
        "effects": {"gravity": [0.0, 0.0, -g]},
        "body": [{"name": "bob1", "mass": m1, "inertia": [1e-9] * 3, "position": [0.0, 0.0, -l1]},
                 {"name": "bob2", "mass": m2, "inertia": [1e-9] * 3, "position": [0.0, 0.0, -l1 - l2]}],
        "joint": [{"name": "pivot", "kind": "revolute", "body1": "ground", "body2": "bob1",
                   "point": [0.0, 0.0, 0.0], "axis": [0.0, 1.0, 0.0]},
                  {"name": "elbow", "kind": "revolute", "body1": "bob1", "body2": "bob2",
                   "point": [0.0, 0.0, -l1], "axis": [0.0, 1.0, 0.0]}],
    }
    lin = flexmb.linearize(d)
    m, l = m1 + m2, l1 + l2
    root = np.sqrt(m * (m * l * l - 4 * m1 * l1 * l2))
    w = np.sqrt(g * np.array([m * l - root, m * l + root]) / (2 * m1 * l1 * l2))
    np.testing.assert_allclose(lin.frequencies_hz, w / (2 * np.pi), rtol=1e-6)
    assert lin.a.shape == (4, 4) and lin.null_space.shape == (12, 2)
    # The eigenvalues of A are the modes' (numpy's own eigen solve of the same matrix).
    ev = np.linalg.eigvals(lin.a)
    np.testing.assert_allclose(sorted(np.abs(ev))[::2], 2 * np.pi * lin.frequencies_hz, rtol=1e-9)
    flexmb.Scene.from_dict(d).to_file(tmp_path / "dp.toml")
    out = run_cli(cli, "linearize", tmp_path / "dp.toml", "--json")
    assert out.returncode == 0, out.stderr
    assert [x["frequency_hz"] for x in json.loads(out.stdout)["modes"]] == lin.frequencies_hz.tolist()
    # The state-space model: the static gain from the pivot torque to the pivot angle is
    # the inverse gravity stiffness 1 / ((m1 + m2) g l1); A, B, C, D as --out writes them.
    assert lin.gain("pivot.angle", "pivot.torque") == pytest.approx(1 / (m * g * l1), rel=1e-6)
    assert lin.gain("elbow.angle", "elbow.torque") == pytest.approx(1 / (m2 * g * l2) + 1 / (m * g * l1), rel=1e-6)
    out = run_cli(cli, "linearize", tmp_path / "dp.toml", "--out", tmp_path / "lin")
    assert out.returncode == 0, out.stderr
    import scipy.io
    for name, mat in [("A", lin.a), ("B", lin.b), ("C", lin.c), ("D", lin.d)]:
        np.testing.assert_array_equal(scipy.io.mmread(tmp_path / "lin" / f"{name}.mtx"), mat)
    saved = json.loads((tmp_path / "lin" / "modes.json").read_text())
    assert tuple(saved["inputs"]) == lin.inputs and tuple(saved["outputs"]) == lin.outputs
