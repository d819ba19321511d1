"""Sweeps: a scene solved over a grid of parameter values, serially, on local processes or on Dask.

The grid is the product of `NAME=START:STOP:COUNT` axes (numpy.linspace), in C order (the last axis
varies fastest). A *line* is the set of points along the last axis with the other axes fixed: it
is the unit of work (a chunk), solved in order with warm starts (a stationary Newton solve from
the previous point of the line that succeeded; a cold `solve` for the first point, or where the
warm solve fails, noted in the record's `start`). Every point yields one record, `ok` or
`failed` with the one-line reason; none is dropped, filled in or retried silently.

Workers receive the declarative scene (a picklable Scene or its catalogue name) and rebuild the
NLP themselves: no CasADi object crosses a process. The records are plain data (floats and
strings), returned in grid order whatever the order in which the chunks finish.

Instead of a grid, a list of parameter sets (`points`, read from a CSV by `read_points`): each point
is a chunk of its own, solved cold. Output: `write_csv`, or `write_netcdf` (xarray; the grid axes as
labelled dimensions, or a `point` dimension).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SceneError, SolveError
from .scene.model import Scene
from .scene.model import load as load_scene
from .solution import Solution
from .solvers import solve
from .transcription.radau import Mesh

COLUMNS = ("status", "message", "start", "theta0", "thetal", "energy", "error_estimate", "stable", "verdict",
           "lambda_min")


@dataclass(frozen=True)
class Axis:
    """One grid axis: a numeric parameter and its values."""

    name: str
    values: tuple[float, ...]


def parse_axis(spec: str) -> Axis:
    """`NAME=START:STOP:COUNT` (COUNT ≥ 1 points from START to STOP inclusive) as an Axis."""
    try:
        name, rng = spec.split("=", 1)
        start, stop, count = rng.split(":")
        n = int(count)
        a, b = float(start), float(stop)
    except ValueError:
        raise SceneError(f"--grid expects NAME=START:STOP:COUNT, got {spec!r}") from None
    if n < 1 or not (math.isfinite(a) and math.isfinite(b)):
        raise SceneError(f"--grid {spec!r}: COUNT must be >= 1 and START, STOP finite")
    return Axis(name.strip(), tuple(float(v) for v in np.linspace(a, b, n)))


def grid_lines(axes: list[Axis]) -> list[list[tuple[int, dict[str, float]]]]:
    """The grid's points as (index in C order, values), grouped in lines along the last axis."""
    if not axes:
        return [[(0, {})]]
    *outer, last = axes
    lines, index = [], 0
    for combo in np.ndindex(*[len(ax.values) for ax in outer]) if outer else [()]:
        base = {ax.name: ax.values[k] for ax, k in zip(outer, combo)}
        line = []
        for v in last.values:
            line.append((index, dict(base, **{last.name: v})))
            index += 1
        lines.append(line)
    return lines


def read_points(path: str) -> tuple[list[str], list[dict[str, float]]]:
    """A points file: a CSV whose header names the parameters, one parameter set per row (numbers)."""
    try:
        with open(path, newline="") as fh:
            rows = [row for row in csv.reader(fh) if row and any(c.strip() for c in row)]
    except OSError as exc:
        raise SceneError(f"--points {path}: {exc.strerror}") from None
    if len(rows) < 2:
        raise SceneError(f"--points {path}: needs a header naming the parameters and at least one row")
    names = [c.strip() for c in rows[0]]
    if len(set(names)) != len(names) or not all(names):
        raise SceneError(f"--points {path}: the header must name each parameter once, got {rows[0]}")
    points = []
    for k, row in enumerate(rows[1:], 2):
        if len(row) != len(names):
            raise SceneError(f"--points {path}, line {k}: {len(row)} values for {len(names)} parameters")
        try:
            vals = [float(c) for c in row]
        except ValueError:
            raise SceneError(f"--points {path}, line {k}: not a number in {row}") from None
        if not all(math.isfinite(v) for v in vals):
            raise SceneError(f"--points {path}, line {k}: values must be finite")
        points.append(dict(zip(names, vals)))
    return names, points


def point_lines(points: list[dict[str, float]]) -> list[list[tuple[int, dict[str, float]]]]:
    """A list of parameter sets as chunks of one point each (no order to warm-start along: each point
    is solved cold, exactly as if it were solved alone)."""
    return [[(i, dict(p))] for i, p in enumerate(points)]


# -- the work of one chunk (runs in a worker) --------------------------------------------------------------
def _record(sol: Solution, stability: bool) -> dict[str, Any]:
    """The sweep's flat record of a solution, taken from `Solution.record()` (free boundaries by name)."""
    full = sol.record(stability=stability)
    rec: dict[str, Any] = {"status": "ok", "message": ""}
    rec.update({k: float(v) for k, v in full["free"].items()})
    rec.update(theta0=full["theta0"], thetal=full["thetal"], energy=full["energy"],
               error_estimate=sol.error_estimate)
    if stability:
        st = full["stability"]
        rec.update(stable=st["stable"], verdict=st["verdict"], lambda_min=st["lambda_min"])
    return rec


def _one_line(message: str) -> str:
    return " ".join(str(message).split()) or "failed"


def solve_line(task: dict[str, Any]) -> list[tuple[int, dict[str, Any]]]:
    """Solve one grid line in order, warm-starting along it: [(index, record)], one per point."""
    sc = task["scene"] if isinstance(task["scene"], Scene) else load_scene(task["scene"])
    mesh = Mesh.uniform(task["intervals"], task["degree"])
    prev: Solution | None = None
    out = []
    for index, values in task["points"]:
        params = dict(task["params"], **values)
        sol, start, message = None, "cold", ""
        if prev is not None:
            try:
                sol = solve(sc, params, mesh=mesh, method="stationary", start=prev, vary=tuple(values))
                start = "warm"
            except (SceneError, SolveError) as exc:
                message = _one_line(exc)
        if sol is None:
            try:
                sol = solve(sc, params, mesh=mesh, method=task.get("method", "auto"), vary=tuple(values))
            except (SceneError, SolveError) as exc:
                message = _one_line(exc)
        try:
            rec = _record(sol, task["stability"]) if sol is not None else None
        except (SolveError, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            rec, message = None, _one_line(f"stability: {exc}")
        if rec is None:
            rec = {"status": "failed", "message": message}
        else:
            prev = sol
        rec["start"] = start
        out.append((index, {**values, **rec}))
    return out


def _batch_record(sol: Solution, stability: bool) -> dict[str, Any]:
    """`_record` of a batched solution, read from the Solution directly (the same values; its stability
    analysis as the single solve's)."""
    rec: dict[str, Any] = {"status": "ok", "message": ""}
    rec.update({k: float(v) for k, v in sol.free.items()})
    rec.update(theta0=sol.theta0, thetal=sol.thetal, energy=sol.energy, error_estimate=sol.error_estimate)
    if stability:
        st = sol.stability()
        rec.update(stable=st.stable, verdict=st.verdict, lambda_min=float(st.lambda_min))
    return rec


def solve_lines(task: dict[str, Any]) -> list[tuple[int, dict[str, Any]]]:
    """Solve several grid lines at once (`solve_batch`: the lines as lanes, batched Newton across them, the
    single solve where the batch does not certify a point): [(index, record)], one per point, the records
    as `solve_line` gives them ('start': 'warm' for a point warm-started along its line, batched or not)."""
    from .solvers.batch import solve_batch

    sc = task["scene"] if isinstance(task["scene"], Scene) else load_scene(task["scene"])
    mesh = Mesh.uniform(task["intervals"], task["degree"])
    lines = task["lines"]
    res = solve_batch(sc, [[values for _, values in line] for line in lines], task["params"], mesh=mesh,
                      method=task.get("method", "auto"))
    out = []
    for k, (index, values) in enumerate(p for line in lines for p in line):
        sol, rec, message = res.solutions[k], None, res.messages[k]
        try:
            rec = _batch_record(sol, task["stability"]) if sol is not None else None
        except (SolveError, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            message = _one_line(f"stability: {exc}")
        if rec is None:
            rec = {"status": "failed", "message": message}
        rec["start"] = "warm" if sol is not None and res.starts[k] in ("batch", "warm") else "cold"
        out.append((index, {**values, **rec}))
    return out


def _run_task(task: dict[str, Any]) -> list[tuple[int, dict[str, Any]]]:
    """One chunk: several lines batched (`solve_lines`) or one line point by point (`solve_line`)."""
    return solve_lines(task) if "lines" in task else solve_line(task)


BATCH_LINES = 32  # grid lines per batched task (fixed: the same tasks, and records, however they are run; 32 lanes
# of 4 points fill a round of solvers.batch.MAX_BATCH = 128, each task pays one cold solve)


def _batched_tasks(tasks: list[dict]) -> list[dict]:
    """The line tasks grouped for the batch path, BATCH_LINES lines a task, in grid order."""
    size = BATCH_LINES
    groups = [tasks[i : i + size] for i in range(0, len(tasks), size)]
    return [dict({k: v for k, v in g[0].items() if k != "points"}, lines=[t["points"] for t in g]) for g in groups]


# -- running the chunks -------------------------------------------------------------------------------------
def _serial(tasks: list[dict], done: Callable[[list], None]) -> None:
    for task in tasks:
        done(_run_task(task))


def _processes(tasks: list[dict], done: Callable[[list], None], workers: int) -> None:
    import concurrent.futures as cf
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")  # a clean interpreter per worker: no inherited CasADi state
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(_run_task, t) for t in tasks]
        for fut in cf.as_completed(futures):
            done(fut.result())


def _dask(tasks: list[dict], done: Callable[[list], None], scheduler: Any) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SceneError("--scheduler needs Dask distributed: pip install \".[dask]\"") from None
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = client.map(_run_task, tasks, pure=False)
        for fut in as_completed(futures):
            done(fut.result())
    finally:
        if client is not scheduler:
            client.close()


def sweep(
    scene: Scene | str,
    axes: list[Axis],
    params: dict[str, Any] | None = None,
    *,
    intervals: int = 10,
    degree: int = 6,
    method: str = "auto",
    stability: bool = True,
    workers: int | None = 1,
    scheduler: Any = None,
    progress: bool = False,
    points: list[dict[str, float]] | None = None,
    batch: bool = True,
) -> list[dict[str, Any]]:
    """Records of every grid point, in grid order (C order, the last axis fastest), or of every
    parameter set of `points` in its order (then `axes` must be empty; each point solved cold).

    workers: local processes (1: in this process); scheduler: a Dask distributed address or Client
    (then workers is ignored). progress: a tqdm bar on stderr (points done, failures, rate).
    batch: solve the lines of a grid together (`solvers.batch.solve_batch`: batched Newton across lines,
    the single solve where the batch does not certify a point; records as without it); False: line by
    line, point by point. A points list is always solved point by point.
    """
    sc = load_scene(scene) if isinstance(scene, str) else scene
    if points is not None and axes:
        raise SceneError("--points and --grid exclude each other")
    names = [ax.name for ax in axes] if points is None else sorted({k for p in points for k in p})
    for name in names:
        if name not in sc.numeric_names():
            raise SceneError(f"{'--grid' if points is None else '--points'} {name}: not a numeric parameter of "
                             f"{sc.name}; one of {', '.join(sc.numeric_names())}")
    base = dict(params or {})
    sc.params(base)  # unknown names and values outside their declared ranges: SceneError now
    Mesh.uniform(intervals, degree)
    payload = scene if isinstance(scene, str) else sc
    tasks = [{"scene": payload, "params": base, "points": line, "intervals": intervals, "degree": degree,
              "method": method, "stability": stability}
             for line in (grid_lines(axes) if points is None else point_lines(points))]
    total = sum(len(t["points"]) for t in tasks)
    if batch and points is None and axes:
        tasks = _batched_tasks(tasks)
    records: dict[int, dict[str, Any]] = {}
    bar, failed = _bar(total, progress), [0]

    def done(chunk: list) -> None:
        for index, rec in chunk:
            records[index] = rec
            failed[0] += rec["status"] != "ok"
        if bar is not None:
            bar.update(len(chunk))
            bar.set_postfix(failed=failed[0], refresh=False)

    try:
        if scheduler is not None:
            _dask(tasks, done, scheduler)
        elif (workers or os.cpu_count() or 1) > 1:
            _processes(tasks, done, workers or os.cpu_count() or 1)
        else:
            _serial(tasks, done)
    finally:
        if bar is not None:
            bar.close()
    return [records[i] for i in range(total)]


def _bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="pt", desc="sweep", smoothing=0.1)


def write_csv(records: Iterable[dict[str, Any]], axes: list[Axis], path: str) -> None:
    """One row per point: the grid parameters, status, message, free boundaries, end angles, energy,
    error estimate, stability (floats written exactly, repr)."""
    records = list(records)
    names = _names(axes)
    cols = columns(records, names)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for rec in records:
            w.writerow([_cell(rec.get(c)) for c in cols])


def _names(axes: list) -> list[str]:
    """Parameter names of the columns: grid axes (Axis) or the names of a points file (str)."""
    return [ax.name if isinstance(ax, Axis) else str(ax) for ax in axes]


def columns(records: list[dict[str, Any]], axes: list) -> list[str]:
    """The CSV's columns: parameters, status, message, free boundaries, then the fixed columns."""
    names = _names(axes)
    free: list[str] = []
    for rec in records:
        free += [k for k in rec if k not in names and k not in COLUMNS and k not in free]
    return names + ["status", "message"] + free + [c for c in COLUMNS if c not in ("status", "message")]


_TEXT = ("status", "message", "start", "verdict")


def write_netcdf(records: Iterable[dict[str, Any]], axes: list, path: str) -> None:
    """The CSV's content as a NetCDF file through xarray (`pip install ".[netcdf]"`): over a grid,
    arrays with the axes as labelled dimensions (coordinates: the axis values); for a points file, a
    `point` dimension with the parameters as variables. Text columns as strings; `stable` as 1/0
    (NaN where not computed); missing numbers as NaN. Written by scipy's netCDF-3 writer."""
    try:
        import xarray as xr
    except ImportError:
        raise SceneError('NetCDF output needs xarray: pip install ".[netcdf]"') from None
    records = list(records)
    grid = all(isinstance(ax, Axis) for ax in axes) and bool(axes)
    dims = [ax.name for ax in axes] if grid else ["point"]
    shape = tuple(len(ax.values) for ax in axes) if grid else (len(records),)
    data = {}
    for col in columns(records, axes):
        if grid and col in dims:
            continue
        vals = [rec.get(col) for rec in records]
        if col in _TEXT:
            arr = np.array(["" if v is None else str(v) for v in vals], dtype=object)
        else:
            arr = np.array([np.nan if v is None else float(v) for v in vals], dtype=float)
        data[col] = (dims, arr.reshape(shape))
    coords = {ax.name: list(ax.values) for ax in axes} if grid else {"point": np.arange(len(records))}
    ds = xr.Dataset(data, coords=coords, attrs={"title": "ocp-elastica sweep", "order": "C (last axis fastest)"})
    ds["stable"].attrs["meaning"] = "1 stable, 0 not stable, NaN not computed or failed"
    ds.to_netcdf(path, engine="scipy")


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)
