"""fem from Python: external matrices from numpy, models from TOML, dicts, gmsh and
arguments, against outside references and the command line."""

import json

import numpy as np
import pytest
import scipy.io
import scipy.sparse

import flexmb
from conftest import FIXTURES, run_cli

# Abaqus C3D8 rotor, dense LAPACK on its matrices (fixtures/rotor/README.md).
ROTOR_HZ = [1046.370133, 1046.370133, 1878.240902, 2123.297030, 2245.521147,
            2386.879290, 2842.047262, 2842.047262, 3945.717064, 3945.717064]


def rotor():
    k = scipy.io.mmread(FIXTURES / "rotor" / "K.mtx")
    m = scipy.io.mmread(FIXTURES / "rotor" / "M.mtx")
    return k, m


@pytest.mark.parametrize("form", ["dense", "sparse"])
def test_rotor_modes_from_numpy_arrays_match_the_abaqus_reference(form):
    k, m = rotor()
    if form == "dense":
        k, m = k.toarray(), m.toarray()
    else:
        k, m = scipy.sparse.csr_matrix(k), scipy.sparse.csc_matrix(m)
    r = flexmb.eigen(k, m, modes=16)
    # Six rigid-body modes (free-free): below 1 Hz against 1046 Hz of the first elastic.
    assert np.all(np.abs(r.frequencies_hz[:6]) < 1.0)
    # Reference: 7 significant digits as printed; tolerance 1e-6 relative.
    np.testing.assert_allclose(r.frequencies_hz[6:], ROTOR_HZ, rtol=1e-6)
    assert r.sturm is not None and r.sturm["ok"]
    assert r.shapes.shape == (16, 345)
    # Mass-normalised: phi^T M phi = I (an independent check with scipy's product).
    mm = scipy.sparse.csr_matrix(m) if form == "dense" else m
    g = r.shapes @ (mm @ r.shapes.T)
    np.testing.assert_allclose(g, np.eye(16), atol=1e-8)


def test_matrices_from_numpy_equal_the_command_line_on_the_same_files(cli, tmp_path):
    k, m = rotor()
    r = flexmb.eigen(k, m, modes=12)
    out = run_cli(cli, "eigen", "--matrices", FIXTURES / "rotor" / "K.mtx", FIXTURES / "rotor" / "M.mtx",
                  "--modes", "12", "--json")
    assert out.returncode == 0, out.stderr
    ref = [mode["frequency_hz"] for mode in json.loads(out.stdout)["modes"]]
    # The same solver on the same matrices: equal bit for bit.
    assert r.frequencies_hz.tolist() == ref


def test_one_triangle_is_refused_with_a_clear_error():
    k, m = rotor()
    with pytest.raises(flexmb.FlexmbError, match="K is not symmetric"):
        flexmb.eigen(scipy.sparse.tril(k), m, modes=4)
    with pytest.raises(flexmb.FlexmbError, match="K is 345 x 345 but M is 3 x 3"):
        flexmb.eigen(k, np.eye(3), modes=4)


def test_model_file_dict_and_command_line_give_the_same_modes(cli, tmp_path):
    path = FIXTURES / "flexible" / "plate.toml"
    a = flexmb.eigen(flexmb.Model.from_file(path), modes=10)
    out = run_cli(cli, "eigen", path, "--modes", "10", "--json")
    assert out.returncode == 0, out.stderr
    ref = [mode["frequency_hz"] for mode in json.loads(out.stdout)["modes"]]
    assert a.frequencies_hz.tolist() == ref
    # The same model built from arguments (the built-in mesher's rectangle).
    b = flexmb.eigen(flexmb.shell_model({"lx": 1.0, "ly": 0.4, "nx": 10, "ny": 4}, units="SI",
                                        sections=[{"elements": "all", "kind": "isotropic", "E": 7.0e10,
                                                   "nu": 0.3, "density": 2700.0, "thickness": 0.005}],
                                        node_sets=[{"name": "tip", "near": [1.0, 0.2, 0.0]}]), modes=10)
    assert b.frequencies_hz.tolist() == ref
    assert a.shapes.shape == (10, 55, 6)


def test_gmsh_model_from_arguments_matches_the_built_in_mesher():
    # fixtures/plate: gmsh's 12 x 8 transfinite quads of a 0.6 x 0.4 plate, edge x = 0 the
    # physical group "clamped": the same mesh as the built-in rectangle (node order aside).
    sec = [{"elements": "all", "kind": "isotropic", "E": 7.0e10, "nu": 0.3, "density": 2700.0, "thickness": 0.005}]
    g = flexmb.shell_model(FIXTURES / "plate" / "plate-v41.msh", sec, units="SI",
                           fix=[{"nodes": "clamped", "dofs": [1, 2, 3, 4, 5, 6]}])
    r = flexmb.shell_model({"lx": 0.6, "ly": 0.4, "nx": 12, "ny": 8}, sec, units="SI",
                           fix=[{"nodes": "x0", "dofs": [1, 2, 3, 4, 5, 6]}])
    assert g.nodes.shape == r.nodes.shape == (117, 3)
    fg = flexmb.eigen(g, modes=6).frequencies_hz
    fr = flexmb.eigen(r, modes=6).frequencies_hz
    np.testing.assert_allclose(fg, fr, rtol=1e-9)
    # Outside reference: a clamped-free strip's first bending frequency from Euler-Bernoulli
    # beam theory with the plate modulus E / (1 - nu^2), 1.875^2 sqrt(D / (rho t)) / (2 pi L^2);
    # a 0.6 x 0.4 plate is a wide beam, within 2%.
    e, nu, rho, t, length = 7.0e10, 0.3, 2700.0, 0.005, 0.6
    d = e * t**3 / (12 * (1 - nu**2))
    f1 = 1.8751**2 * np.sqrt(d / (rho * t)) / (2 * np.pi * length**2)
    assert abs(fg[0] / f1 - 1) < 0.02


def test_bad_model_input_names_the_field():
    with pytest.raises(flexmb.FlexmbError, match="section"):
        flexmb.shell_model({"lx": 1.0, "ly": 1.0, "nx": 2, "ny": 2},
                           [{"elements": "all", "kind": "isotropic", "E": -1.0, "nu": 0.3, "density": 1.0,
                             "thickness": 0.1}])
    with pytest.raises(flexmb.FlexmbError, match="no_such.toml"):
        flexmb.Model.from_file("no_such.toml")


def test_the_type_stubs_name_what_the_native_module_has():
    # Every name the stub declares exists in the module and the reverse, so the stubs
    # cannot drift from crates/py/src.
    import ast
    import pathlib

    import flexmb._flexmb as native

    tree = ast.parse(pathlib.Path(flexmb.__file__).with_name("_flexmb.pyi").read_text())
    declared = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    declared |= {t.target.id for t in tree.body if isinstance(t, ast.AnnAssign)}
    public = {n for n in dir(native) if not n.startswith("_")} | {"__version__"}
    assert declared == public
    for cls in ("Model", "ModalBody", "Scene"):
        node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
        methods = {f.name for f in node.body if isinstance(f, ast.FunctionDef)}
        have = {n for n in dir(getattr(native, cls)) if not n.startswith("_")}
        assert methods == have, cls
