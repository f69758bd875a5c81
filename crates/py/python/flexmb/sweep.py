"""Parameter sweeps on Dask distributed.

``sweep(base, {"cable_length": [12, 15, 18]})`` runs one case per combination of the
values on a ``distributed.Client`` (a ``LocalCluster`` by default; pass any client: a
``dask_jobqueue.SLURMCluster``'s, a scheduler's address). Each case is a scene:

- ``base`` a ``Scene``, a SCENE.toml path or a scene dict: the parameter names are paths
  into it (``joint.hinge.stiffness``, ``force.0.length``, ``simulation.end_time``; after
  an array of tables an index or an element's ``name``);
- ``base`` a function: ``base(**values)`` returns the case's ``Scene`` (e.g.
  ``lambda cable_length: flexmb.satellite.ground_test(cable_length, modal)``);
- ``kind="procedure"`` and ``base`` a procedure file: the names are paths into it
  (``flexible.normal_modes``, ``thresholds.static_threshold``), each case the paper's
  whole procedure, its row the convergence pick and each final run's loads.

Every case runs through the same Rust code as ``flexmb sweep MANIFEST.csv --index N``
into the shared ``cache`` folder, content-addressed (the scene text and the bytes of
the modal files it reads): a case already there, from this sweep or another, from this
machine or another worker, is read back, not run. A failed case is a row with its
error; the others go on. The result is a tidy table, one row per case. docs/sweeps.md.
"""

from __future__ import annotations

import itertools
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, List, Mapping, Optional, Sequence, Union

from . import _flexmb
from ._flexmb import FlexmbError, Scene

PathLike = Union[str, "os.PathLike[str]"]
Base = Union[Scene, PathLike, Mapping[str, Any], Callable[..., Scene]]


def _cases(params: Optional[Mapping[str, Sequence[Any]]], cases: Optional[Iterable[Mapping[str, Any]]]):
    """The cases: the grid of ``params`` (every combination, in order), or ``cases``."""
    if (params is None) == (cases is None):
        raise FlexmbError("sweep: give either params (a grid: name -> values) or cases (a list of dicts)")
    if cases is not None:
        return [dict(c) for c in cases]
    names = list(params)
    for n in names:
        if isinstance(params[n], (str, bytes)) or not hasattr(params[n], "__iter__"):
            raise FlexmbError(f"sweep: params[{n!r}] must be a list of values")
    return [dict(zip(names, combo)) for combo in itertools.product(*(list(params[n]) for n in names))]


def _default(o: Any) -> Any:
    """numpy scalars and arrays as plain values in JSON."""
    if hasattr(o, "tolist"):
        return o.tolist()
    raise FlexmbError(f"a {type(o).__name__} value: expected numbers, strings, booleans, lists and dicts")


def _dumps(v: Any) -> str:
    """JSON of a case's values (numpy values as plain ones; NaN and infinities refused)."""
    try:
        return json.dumps(v, default=_default, allow_nan=False)
    except ValueError as e:
        raise FlexmbError(f"sweep values {v!r}: every number must be finite ({e})") from None


def _plain(v: Mapping[str, Any]) -> dict:
    """A case's values as plain Python values (numpy ones converted)."""
    return json.loads(_dumps(dict(v)))


def _is_plain(v: Mapping[str, Any]) -> bool:
    try:
        _dumps(dict(v))
        return True
    except FlexmbError:
        return False


def _scene_of(base: Base, values: Mapping[str, Any]) -> Scene:
    """The case's scene: ``base(**values)``, or ``base`` with the values set at paths."""
    if callable(base) and not isinstance(base, Scene):
        s = base(**values)
        if not isinstance(s, Scene):
            raise FlexmbError(f"sweep: base(**{values!r}) returned {type(s).__name__}, not a flexmb.Scene")
        return s
    if isinstance(base, Mapping):
        scene = Scene.from_dict(dict(base), ".")
    elif isinstance(base, Scene):
        scene = base
    else:
        scene = Scene.from_file(os.fspath(base))
    return scene.with_values(dict(values))


def _guarded(task: Callable[[], str], params_json: str) -> dict:
    """A case's row from ``task`` (the native runner's JSON), or, if it raises, the row
    ``{"status": "failed", "error": ...}``; with the task's wall time. Never raises."""
    t0 = time.perf_counter()
    try:
        row = json.loads(task())
        row["status"] = "ok"
    except Exception as e:  # noqa: BLE001 - every failure becomes the case's row
        row = {"status": "failed", "error": f"{type(e).__name__}: {e}", "params": json.loads(params_json)}
    row["case_wall_s"] = time.perf_counter() - t0
    return row


def _run_case(text: str, base_dir: str, params_json: str, cache: str) -> dict:
    """One scene case on a worker (a top-level function: it pickles by name)."""
    def task() -> str:
        scene = Scene.from_toml(text, os.path.join(base_dir, "scene.toml"))
        return _flexmb.run_case(scene, params_json, cache)
    return _guarded(task, params_json)


def _run_procedure_case(path: str, params_json: str, cache: str) -> dict:
    """One procedure case on a worker."""
    return _guarded(lambda: _flexmb.run_procedure_case(path, params_json, cache), params_json)


def _flatten_run(prefix: str, row: Mapping[str, Any], out: dict) -> None:
    """A run's loads, latch times and attitudes as ``PREFIXpeak_force.JOINT`` etc."""
    for group in ("peak_force", "peak_torque", "latch_time"):
        for name, v in row.get(group, {}).items():
            out[f"{prefix}{group}.{name}"] = v
    for body, (yaw, pitch, roll) in row.get("final_attitude_deg", {}).items():
        out[f"{prefix}yaw_deg.{body}"] = yaw
        out[f"{prefix}pitch_deg.{body}"] = pitch
        out[f"{prefix}roll_deg.{body}"] = roll


def _flatten(row: Mapping[str, Any], order: Sequence[str] = ()) -> dict:
    """One tidy table row: parameters (in ``order``, then the others), status, then ``peak_force.JOINT``,
    ``peak_torque.JOINT``, ``latch_time.JOINT``, ``yaw_deg.BODY``, ``pitch_deg.BODY``,
    ``roll_deg.BODY`` and the run's counts."""
    params = row.get("params", {})
    out = {k: params[k] for k in order if k in params}
    out.update({k: v for k, v in params.items() if k not in out})
    for k in ("status", "error", "key", "reused", "case_wall_s", "run_wall_s", "wall_s",
              "completed", "steps", "evaluations", "end_time", "max_constraint_violation", "dir"):
        if k in row:
            out[k] = row[k]
    _flatten_run("", row, out)
    # A procedure case: the pick, the static-mode components, every final run's row.
    if "picked_modes" in row:
        out["picked_modes"] = row["picked_modes"]
        for c, n in row.get("picks", {}).items():
            out[f"picked_modes.{c}"] = n
        out["static_components"] = " ".join(row.get("static_components", []))
    for name, r in row.get("runs", {}).items():
        _flatten_run(f"{name}.", r, out)
    return out


@dataclass
class SweepResult:
    """``rows``: one dict per case in the cases' order (the tidy table's rows);
    ``failed``: those with ``status == "failed"``; ``table``: a pandas DataFrame of the
    rows (None without pandas); ``cache``: the cache folder."""

    rows: List[dict]
    cache: Path

    @property
    def failed(self) -> List[dict]:
        return [r for r in self.rows if r.get("status") != "ok"]

    @property
    def table(self):
        try:
            import pandas as pd
        except ImportError:
            return None
        return pd.DataFrame(self.rows)


class _Progress:
    """A progress bar: tqdm where installed, else a counter line on stderr."""

    def __init__(self, total: int, enabled: bool):
        self.bar = None
        self.done, self.total, self.enabled = 0, total, enabled
        if enabled:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, desc="flexmb sweep", unit="case")
            except ImportError:
                pass

    def step(self, row: dict) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
            if row.get("status") != "ok":
                self.bar.write(f"case {row.get('params')}: {row.get('error')}")
        elif self.enabled:
            print(f"\rflexmb sweep: {self.done}/{self.total} cases", end="", file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.enabled:
            print(file=sys.stderr)


def sweep(base: Base, params: Optional[Mapping[str, Sequence[Any]]] = None, *,
          cases: Optional[Iterable[Mapping[str, Any]]] = None, cache: PathLike = "out/sweep",
          client: Any = None, n_workers: int = 2, progress: bool = True,
          kind: str = "scene") -> SweepResult:
    """Runs every case of ``params`` (a grid: name -> values) or ``cases`` (a list of
    dicts) on Dask and returns the tidy table (``SweepResult``). ``kind``: ``"scene"``
    (``base`` a scene, a scene file, a dict or a function) or ``"procedure"`` (``base``
    a procedure file). ``client``: a
    ``distributed.Client`` (default: a ``LocalCluster`` of ``n_workers`` processes, one
    thread each, closed at the end). Cases whose scene cannot be built fail at once with
    their error; the others run."""
    cache = Path(cache).absolute()
    cache.mkdir(parents=True, exist_ok=True)
    values = _cases(params, cases)
    rows: List[Optional[dict]] = [None] * len(values)
    jobs = _jobs(base, values, kind, os.fspath(cache), rows)
    bar = _Progress(len(values), progress)
    for r in rows:
        if r is not None:
            bar.step(r)
    own = client is None
    if own:
        from distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(cluster)
    try:
        from distributed import as_completed

        # One task per content address: cases that are the same scene (other values that
        # make the same scene) share it, and their rows are its row with their own values.
        futures: dict = {}
        for i, key, fn, args in jobs:
            f = next((g for g, (k, _) in futures.items() if k == key), None)
            if f is None:
                f = client.submit(fn, *args, pure=False, key=f"flexmb-case-{key}-{i}")
                futures[f] = (key, [])
            futures[f][1].append(i)
        for f in as_completed(list(futures)):
            try:
                raw = f.result()
            except Exception as e:  # noqa: BLE001 - a lost worker: the case's row says so
                raw = {"status": "failed", "error": f"{type(e).__name__}: {e}"}
            for i in futures[f][1]:
                row = _flatten({**raw, "params": _plain(values[i])}, list(values[i]))
                rows[i] = row
                bar.step(row)
    finally:
        bar.close()
        if own:
            client.close()
            cluster.close()
    return SweepResult([r for r in rows if r is not None], cache)


def _jobs(base: Base, values: List[dict], kind: str, cache: str, rows: List[Optional[dict]]):
    """The cases as (index, key, task, arguments); a case whose scene cannot be built is
    its failed row in ``rows`` at once."""
    if kind not in ("scene", "procedure"):
        raise FlexmbError(f'sweep: kind = {kind!r}: expected "scene" or "procedure"')
    if kind == "procedure" and (callable(base) or isinstance(base, (Scene, Mapping))):
        raise FlexmbError('sweep(kind="procedure"): base must be a procedure file\'s path')
    jobs = []
    for i, v in enumerate(values):
        try:
            if kind == "procedure":
                # Ordered pairs: the values are set in the order given.
                pairs = _dumps([[k, x] for k, x in v.items()])
                jobs.append((i, f"procedure-{i}", _run_procedure_case, (os.path.abspath(os.fspath(base)), pairs, cache)))
                continue
            pj = _dumps(v)
            s = _scene_of(base, v)
            args = (s.to_toml(), os.path.abspath(os.fspath(s.base_dir)), pj, cache)
            jobs.append((i, s.case_key(), _run_case, args))
        except Exception as e:  # noqa: BLE001 - a case that cannot be built is a failed row
            rows[i] = _flatten({"status": "failed", "error": f"{type(e).__name__}: {e}", "params": _plain(v) if _is_plain(v) else dict(v)}, list(v))
    return jobs


def run_serial(base: Base, params: Optional[Mapping[str, Sequence[Any]]] = None, *,
               cases: Optional[Iterable[Mapping[str, Any]]] = None, cache: PathLike = "out/sweep",
               kind: str = "scene") -> SweepResult:
    """The same cases one by one in this process, without Dask (same cache, same rows)."""
    cache = Path(cache).absolute()
    values = _cases(params, cases)
    rows: List[Optional[dict]] = [None] * len(values)
    for i, _key, fn, args in _jobs(base, values, kind, os.fspath(cache), rows):
        rows[i] = _flatten({**fn(*args), "params": _plain(values[i])}, list(values[i]))
    return SweepResult([r for r in rows if r is not None], cache)


def collect(cache: PathLike) -> SweepResult:
    """Every case in a cache folder (``runs/*/case.json``: whatever ran into it, one row
    per content address, in the keys' order), e.g. after a Slurm array of ``flexmb
    sweep`` tasks."""
    cache = Path(cache)
    rows = []
    for p in sorted((cache / "runs").glob("*-*/case.json")):
        row = json.loads(p.read_text())
        row.setdefault("status", "ok")
        rows.append(_flatten(row))
    return SweepResult(rows, cache)


def write_manifest(base: Base, params: Optional[Mapping[str, Sequence[Any]]] = None, path: PathLike = "manifest.csv",
                   *, cases: Optional[Iterable[Mapping[str, Any]]] = None) -> Path:
    """Writes a manifest for ``flexmb sweep MANIFEST.csv --index N`` (a Slurm array:
    ``sbatch --array=0-K``): each case's scene is written to ``scenes/case-KEY.toml``
    beside the manifest (modal paths absolute), one row per case: ``scene`` then the
    case's values in ``@NAME`` columns (reported in the case's row, not set again)."""
    import csv

    path = Path(path)
    scenes = path.parent / "scenes"
    scenes.mkdir(parents=True, exist_ok=True)
    values = _cases(params, cases)
    names = list(dict.fromkeys(k for v in values for k in v))
    lines = []
    for v in values:
        s = _scene_of(base, v)
        f = scenes / f"case-{s.case_key()}.toml"
        # Modal paths absolute: the scene file is read from another folder.
        s.resolved().to_file(os.fspath(f))
        lines.append([f"scenes/{f.name}"] + [_dumps(v[n]) if n in v else "" for n in names])
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scene"] + [f"@{n}" for n in names])
        w.writerows(lines)
    os.replace(tmp, path)
    return path


# `flexmb.sweep` is the function (the package imports it over this module's name): its
# companions are reachable from it too, `flexmb.sweep.collect(...)`.
sweep.run_serial = run_serial  # type: ignore[attr-defined]
sweep.collect = collect  # type: ignore[attr-defined]
sweep.write_manifest = write_manifest  # type: ignore[attr-defined]
