"""The package's functions on the native module: arrays in, arrays and dicts out."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from . import _flexmb
from ._flexmb import FlexmbError, ModalBody, Model, Scene

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class EigenResult:
    """The lowest modes: ``frequencies_hz`` (modes,), ``shapes`` (modes, nodes, 6) for a
    model or (modes, n) for external matrices, mass-normalised; ``sturm`` the Sturm
    check (``below``, ``returned``, ``ok``, ``tau``) or None; ``report`` the whole
    ``eigen --json`` object (docs/eigen-output.md)."""

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    report: dict
    sturm: Optional[dict] = field(default=None)


def _triplets(a: Any, name: str):
    """(n, (rows, cols, values)) of a square numpy array or scipy.sparse matrix."""
    if hasattr(a, "tocoo"):
        c = a.tocoo()
        n = c.shape
        rows, cols, vals = c.row, c.col, c.data
    else:
        d = np.asarray(a, dtype=np.float64)
        if d.ndim != 2:
            raise FlexmbError(f"{name}: expected a square matrix, got an array of shape {d.shape}")
        n = d.shape
        rows, cols = np.nonzero(d)
        vals = d[rows, cols]
    if n[0] != n[1]:
        raise FlexmbError(f"{name}: expected a square matrix, got {n[0]} x {n[1]}")
    return n[0], (
        np.ascontiguousarray(rows, dtype=np.int64),
        np.ascontiguousarray(cols, dtype=np.int64),
        np.ascontiguousarray(vals, dtype=np.float64),
    )


def shell_model(mesh: Union[PathLike, Mapping[str, Any]], sections: Sequence[Mapping[str, Any]], *,
                units: str = "unspecified", fix: Sequence[Mapping[str, Any]] = (),
                node_sets: Sequence[Mapping[str, Any]] = (), loads: Sequence[Mapping[str, Any]] = (),
                pressures: Sequence[Mapping[str, Any]] = (), mass: Optional[str] = None,
                drilling: Optional[float] = None) -> Model:
    """A shell model from arguments: ``mesh`` a gmsh ``.msh`` file (its physical groups
    are the sets) or a NASTRAN deck path, or the built-in mesher's rectangle
    ``{"lx": .., "ly": .., "nx": .., "ny": ..}``; ``sections`` the ``[[section]]``
    tables, ``fix``, ``node_sets``, ``loads``, ``pressures`` the model file's other
    arrays (docs/model-file.md; the same keys, the same checks)."""
    d: dict = {"units": units}
    if isinstance(mesh, Mapping):
        d["mesh"] = {"rect": dict(mesh)}
        base = Path(".")
    else:
        p = Path(mesh).absolute()
        d["mesh"] = {"file": p.name}
        base = p.parent
    if mass is not None:
        d["mass"] = mass
    if drilling is not None:
        d["drilling"] = drilling
    for key, rows in (("node_set", node_sets), ("section", sections), ("fix", fix),
                      ("load", loads), ("pressure", pressures)):
        if rows:
            d[key] = [dict(r) for r in rows]
    return Model.from_dict(d, os.fspath(base))


def eigen(
    model_or_k: Any,
    m: Any = None,
    *,
    modes: int,
    shift: Optional[float] = None,
    tol: Optional[float] = None,
    block: Optional[int] = None,
) -> EigenResult:
    """The lowest ``modes`` modes of a ``Model``, or of external stiffness and mass
    matrices ``K, M`` (numpy arrays or scipy.sparse matrices, both triangles), with the
    Sturm check. ``shift`` below the lowest eigenvalue (default: automatic, negative for
    a free-floating structure). As ``flexmb eigen``."""
    if isinstance(model_or_k, Model):
        if m is not None:
            raise FlexmbError("eigen(model, ...): a model takes no mass matrix")
        f, shapes, report = _flexmb.eigen(model_or_k, modes, shift, tol, block)
    else:
        if m is None:
            raise FlexmbError("eigen(K, M, ...): give the mass matrix M too")
        n, k3 = _triplets(model_or_k, "K")
        nm, m3 = _triplets(m, "M")
        if nm != n:
            raise FlexmbError(f"K is {n} x {n} but M is {nm} x {nm}")
        f, shapes, report = _flexmb.eigen_matrices(n, k3, m3, modes, shift, tol, block)
    rep = json.loads(report)
    return EigenResult(f, shapes, rep, rep.get("sturm"))


def reduce(body: Union[PathLike, Mapping[str, Any]], out: Optional[PathLike] = None,
           *, base_dir: PathLike = ".") -> ModalBody:
    """Reduces a body (a BODY.toml path, or a dict of its keys with ``model`` relative to
    ``base_dir``) to a ``ModalBody``: normal and static modes, orthonormalised, the
    invariants. With ``out`` the ``.modal`` file is written too (as ``flexmb modes
    --out``)."""
    o = None if out is None else os.fspath(out)
    if isinstance(body, Mapping):
        text = _flexmb.toml_from_json(json.dumps(dict(body)))
        return _flexmb.reduce_toml(text, os.fspath(Path(base_dir) / "body.toml"), o)
    return _flexmb.reduce(os.fspath(body), o)


def read_modal(path: PathLike) -> ModalBody:
    """Reads a ``.modal`` file (docs/modal-file.md)."""
    return ModalBody.read(os.fspath(path))


class Results:
    """A run: ``columns`` (the ``results.csv`` header), ``data`` (rows, columns) float64,
    ``summary`` (the ``summary.json`` dict). ``array`` is the same memory as a numpy
    structured array (one field per column); ``to_pandas()`` a DataFrame;
    ``results["panel.q1"]`` one column."""

    def __init__(self, columns: Sequence[str], data: np.ndarray, summary: dict):
        self.columns = list(columns)
        self.data = data
        self.summary = summary

    @property
    def array(self) -> np.ndarray:
        dt = np.dtype([(c, np.float64) for c in self.columns])
        return np.ascontiguousarray(self.data).view(dt).reshape(-1)

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(column)]
        except ValueError:
            raise KeyError(f"no column {column!r} (see .columns)") from None

    def __len__(self) -> int:
        return self.data.shape[0]

    def to_pandas(self):
        """The rows as a pandas DataFrame (pandas must be installed)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Results.to_pandas needs pandas: pip install pandas") from e
        return pd.DataFrame(self.data, columns=self.columns, copy=False)

    def write(self, out: PathLike) -> None:
        """Writes ``out/results.csv`` and ``out/summary.json`` with the command line's
        writer (the same bytes as ``flexmb simulate --out``, but for ``wall_s``)."""
        _flexmb.write_results(os.fspath(out), self.columns, np.ascontiguousarray(self.data),
                              json.dumps(self.summary))

    def __repr__(self) -> str:
        s = self.summary
        return (f"Results({len(self)} rows x {len(self.columns)} columns, {s.get('steps')} steps, "
                f"{len(s.get('events', []))} events, completed={s.get('completed')})")


def simulate(scene: Union[Scene, PathLike, Mapping[str, Any]], out: Optional[PathLike] = None,
             *, base_dir: PathLike = ".") -> Results:
    """Simulates a scene (a ``Scene``, a SCENE.toml path, or a dict of its keys with
    ``modal`` paths relative to ``base_dir``). With ``out`` writes ``results.csv`` and
    ``summary.json`` there (as ``flexmb simulate --out``). Ctrl-C stops the run and
    raises KeyboardInterrupt."""
    if isinstance(scene, Mapping):
        scene = Scene.from_dict(dict(scene), os.fspath(base_dir))
    elif not isinstance(scene, Scene):
        scene = Scene.from_file(os.fspath(scene))
    cols, data, summary = _flexmb.simulate(scene)
    r = Results(cols, data, json.loads(summary))
    if out is not None:
        r.write(out)
    return r


@dataclass(frozen=True)
class Linearization:
    """The linearised system about a state at rest or in steady motion
    (``flexmb linearize``): ``a`` the state matrix of ``x = [z; z_dot]``, ``null_space`` N
    (generalised velocities = N z_dot), ``modes`` (each: ``frequency_hz``,
    ``damped_frequency_hz``, ``damping_ratio``, ``re``, ``im``, ``shape``),
    ``rigid_modes``, ``residual_acceleration``; the state-space model
    ``x' = A x + B u, y = C x + D u`` with ``b``, ``c``, ``d`` and the names of its
    ``inputs`` and ``outputs``; ``unsteadiness`` and ``constraint_rate`` (0 for an
    equilibrium or a steady motion on the constraints)."""

    a: np.ndarray
    null_space: np.ndarray
    modes: list
    rigid_modes: int
    residual_acceleration: float
    t: float
    b: Optional[np.ndarray] = None
    c: Optional[np.ndarray] = None
    d: Optional[np.ndarray] = None
    inputs: tuple = ()
    outputs: tuple = ()
    unsteadiness: float = 0.0
    constraint_rate: float = 0.0

    @property
    def frequencies_hz(self) -> np.ndarray:
        return np.array([m["frequency_hz"] for m in self.modes])

    def gain(self, output: str, input: str, s: complex = 0.0) -> complex:
        """The transfer function ``C (s I - A)^-1 B + D`` from one input to one output at
        ``s`` (rad/s; 0: the static gain)."""
        i, j = self.outputs.index(output), self.inputs.index(input)
        n = self.a.shape[0]
        x = np.linalg.solve(s * np.eye(n) - self.a, self.b[:, j])
        g = self.c[i] @ x + self.d[i, j]
        return g.real if s == 0 else g


def linearize(scene: Union[Scene, PathLike, Mapping[str, Any]], at: float = 0.0, *,
              base_dir: PathLike = ".") -> Linearization:
    """The linearised system about the scene's state at time ``at`` (simulated to it: a
    static equilibrium or a steady motion), in independent coordinates through the
    constraint null space, with its named inputs and outputs (docs/linearize.md)."""
    if isinstance(scene, Mapping):
        scene = Scene.from_dict(dict(scene), os.fspath(base_dir))
    elif not isinstance(scene, Scene):
        scene = Scene.from_file(os.fspath(scene))
    j, (a, n, b, c, dm) = _flexmb.linearize(scene, at)
    d = json.loads(j)
    return Linearization(a, n, d["modes"], d["rigid_modes"], d["residual_acceleration"], d["t"],
                         b, c, dm, tuple(d["inputs"]), tuple(d["outputs"]),
                         d["unsteadiness"], d["constraint_rate"])


def read_results(run_dir: PathLike) -> Results:
    """Reads a run folder (``results.csv``, ``summary.json``) back."""
    d = Path(run_dir)
    with open(d / "results.csv") as f:
        columns = f.readline().strip().split(",")
    data = np.loadtxt(d / "results.csv", delimiter=",", skiprows=1, ndmin=2)
    summary = json.loads((d / "summary.json").read_text())
    return Results(columns, data, summary)


@dataclass(frozen=True)
class Report:
    """A procedure's output folder: ``markdown`` (report.md), ``runs`` (the run names
    under ``runs/``); ``run(name)`` reads one back as ``Results``."""

    out: Path
    markdown: str
    runs: list

    def run(self, name: str) -> Results:
        return read_results(self.out / "runs" / name)


def _report(out: Path) -> Report:
    runs = sorted(p.name for p in (out / "runs").iterdir() if p.is_dir()) if (out / "runs").is_dir() else []
    return Report(out, (out / "report.md").read_text(), runs)


def procedure(file: PathLike, out: Optional[PathLike] = None, modes: Optional[int] = None) -> Report:
    """The paper's Fig. 2 procedure on the structure of a procedure file
    (docs/procedure-file.md), as ``flexmb procedure``: reductions, runs, ``report.md``."""
    o = _flexmb.procedure(os.fspath(file), None if out is None else os.fspath(out), modes)
    return _report(Path(o))


def pipeline(out: PathLike = "out/pipeline", *, mesh: str = "built-in", modes: Optional[int] = None,
             config: Optional[PathLike] = None, end_time: Optional[float] = None) -> Report:
    """The main job, the procedure on the satellite (``cargo xtask pipeline``): its
    report with plots, every run, the VTK series (docs/pipeline.md)."""
    o = _flexmb.pipeline(os.fspath(out), mesh, modes, None if config is None else os.fspath(config), end_time)
    return _report(Path(o))
