"""rled from Python: how robust is a tracking controller for a rigid-link
electrically-driven (RLED) robot arm, over its whole uncertainty box?

Every function runs the command of the ``rled`` command line of the same
name, in this process: the same flags, defaults and validation, the same
files. Results come back as ``pyarrow.Table`` objects with the schema and
metadata of the files the command line writes, handed over through the
Arrow C stream interface without copying a buffer (``polars.from_arrow``
takes them without a copy too).

While a command runs, the GIL is released: other Python threads go on.
Ctrl-C stops it within about a second, with ``KeyboardInterrupt``, and
leaves no half-written file. Bad input (a scenario, a flag value) raises
``ValueError`` with the command line's message; a failed run or a missing
GPU adapter raises ``RuntimeError``.

See docs/python.md for a worked example.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import pyarrow as pa

# The Vulkan loader complains on stderr without a runtime folder; the
# command line sets the same default before it starts (rled::gpu).
os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.gettempdir())

from . import _rled  # noqa: E402

__version__: str = _rled.__version__

__all__ = [
    "Scenario",
    "UnconvergedWarning",
    "RunWarning",
    "sweep",
    "simulate",
    "worst",
    "report",
    "adapters",
    "read",
    "run_command",
    "rerun",
]


class RunWarning(RuntimeWarning):
    """A command wrote its results yet did not succeed: the command line
    would exit 1 (a theorem violation, a diverged arm). The message says why."""


class UnconvergedWarning(RunWarning):
    """A sweep's dt/2 check found its step size too coarse (the command line
    would exit 3): its results are written, and the message says which dt
    to try."""


PathLike = Union[str, "os.PathLike[str]"]


class Scenario:
    """A scenario, as the command line reads it: a built-in name or a TOML
    file, validated when loaded."""

    __slots__ = ("_t",)

    def __init__(self, _tuple: Tuple[str, str, Optional[str], Optional[str], bool]):
        self._t = _tuple

    @classmethod
    def load(cls, path_or_builtin_name: PathLike) -> "Scenario":
        """Reads a scenario file, or a built-in scenario by name
        (``mc_robust_box50``, ``paper_fig2``, ``mc_puma560_box30``, …), and
        validates it. A bad file raises ``ValueError`` naming the file, the
        key and the reason."""
        return cls(_rled.load_scenario(os.fspath(path_or_builtin_name)))

    @classmethod
    def from_toml(cls, text: str) -> "Scenario":
        """A scenario from its TOML text, validated as a file is; a relative
        ``arm.urdf`` starts from the working folder."""
        return cls(_rled.scenario_from_text(text, os.getcwd()))

    @property
    def name(self) -> str:
        """The scenario's ``name``: where its outputs go by default."""
        return self._t[0]

    @property
    def path(self) -> Optional[Path]:
        """The file it was read from; None for a built-in or a changed copy."""
        return Path(self._t[2]) if self._t[2] else None

    @property
    def is_builtin(self) -> bool:
        """Whether it is a built-in scenario, unchanged."""
        return self._t[4]

    def to_toml(self) -> str:
        """The scenario's TOML text, as a file would hold it."""
        return self._t[1]

    def with_(self, **overrides: Any) -> "Scenario":
        """A copy with scenario keys set, validated again: ``eps_e=5.0``,
        ``k_l=20``, ``box_scale=1.4`` (the box scaled as ``--box-scale``),
        or any key by its dotted path, ``**{"integration.dt": 1e-5}``. The
        copy's name carries the overrides (``mc_robust_box50-eps_e=5.0``)
        unless ``name=`` is given, so that its outputs never collide with
        the original's. An unknown key or a bad value raises ``ValueError``."""
        return Scenario(_rled.scenario_with(self._t, dict(overrides)))

    def __repr__(self) -> str:
        where = "built-in" if self.is_builtin else (str(self.path) if self.path else "in memory")
        return f"Scenario({self.name!r}, {where})"

    def _argument(self, folder: Path) -> str:
        """What the command line is given for this scenario: the built-in's
        name (where no file or folder of that name is in the working folder,
        which the command line would read instead), the file it came from
        while that file still holds this text, or else a file written into
        ``folder``, its relative ``arm.urdf`` made absolute."""
        if self.is_builtin and not Path(self.name).exists():
            return self.name
        if self.path is not None and self.path.is_file() and self.path.read_text(encoding="utf-8") == self.to_toml():
            return str(self.path)
        name, text, _, _, _ = _rled.scenario_with(self._t, {}) if self._t[3] else self._t
        path = folder / f"{name}.toml"
        path.write_text(text, encoding="utf-8")
        return str(path)


ScenarioLike = Union[Scenario, str, "os.PathLike[str]"]


def _scenario(s: ScenarioLike) -> Scenario:
    return s if isinstance(s, Scenario) else Scenario.load(s)


def _progress_bar(enabled: bool, what: str):
    """A callback drawing a tqdm bar, or None: without tqdm, or when not
    asked for, nothing is drawn (no ``\\r`` in a notebook's output)."""
    if not enabled:
        return None, None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None, None
    bar = tqdm(total=0, unit="arm", desc=what, leave=False)

    def update(done: int, total: int) -> None:
        if bar.total != total:
            bar.total = total
            bar.refresh()
        bar.update(done - bar.n)

    return update, bar


def run_command(args: Sequence[str], progress: bool = False) -> Tuple[int, str, List[str]]:
    """Runs ``rled ARGS…`` in this process, as the command line would, and
    returns (exit status, standard output, messages). Bad input raises
    ``ValueError``, a failed run ``RuntimeError``; a status of 1 or 3 means
    the command wrote its outputs yet did not succeed (see the messages)."""
    update, bar = _progress_bar(progress, str(args[0]) if args else "rled")
    try:
        return _rled.run([str(a) for a in args], update)
    finally:
        if bar is not None:
            bar.close()


def _warn_for(status: int, messages: List[str]) -> None:
    text = "\n".join(messages) or f"exit status {status}"
    if status == 3:
        warnings.warn(UnconvergedWarning(text), stacklevel=3)
    elif status != 0:
        warnings.warn(RunWarning(text), stacklevel=3)
    else:
        for m in messages:
            if "warning" in m:
                warnings.warn(RuntimeWarning(m), stacklevel=3)


def read(path: PathLike) -> pa.Table:
    """A file rled wrote (results, merge, trajectory), every checksum
    checked, as a table with the file's metadata in its schema."""
    return pa.RecordBatchReader.from_stream(_rled.read_table(os.fspath(path))).read_all()


def _flag(args: List[str], name: str, value: Any) -> None:
    if value is None or value is False:
        return
    if value is True:
        args.append(name)
    else:
        args += [name, str(value)]


def _common(args: List[str], seed, t_end, dt, box_scale, threads, precision, backend, adapter, force, resume) -> None:
    _flag(args, "--seed", seed)
    _flag(args, "--t-end", t_end)
    _flag(args, "--dt", dt)
    _flag(args, "--box-scale", box_scale)
    _flag(args, "--threads", threads)
    _flag(args, "--precision", precision)
    _flag(args, "--backend", backend)
    _flag(args, "--adapter", adapter)
    _flag(args, "--force", force)
    _flag(args, "--resume", resume)


def _design_flags(args: List[str], design: Optional[Mapping[str, Iterable[float]]], zip_: bool) -> None:
    if design is None:
        return
    if not isinstance(design, Mapping):
        raise TypeError("design is a mapping of axis names to their values, e.g. {'eps_l': [0.1, 1, 10]}")
    for axis, values in design.items():
        args += ["--design", f"{axis}=" + ",".join(repr(float(v)) if not isinstance(v, int) else str(v) for v in values)]
    _flag(args, "--design-zip", zip_)


class _Workspace:
    """Where a command writes: the caller's ``out``, or a private temporary
    folder removed afterwards (nothing is left behind)."""

    def __init__(self, out: Optional[PathLike], default_name: str):
        self._tmp = tempfile.mkdtemp(prefix="rled-")
        self.folder = Path(self._tmp)
        self.out = Path(out) if out is not None else self.folder / default_name

    def __enter__(self) -> "_Workspace":
        return self

    def __exit__(self, *exc: Any) -> None:
        shutil.rmtree(self._tmp, ignore_errors=True)


def sweep(
    scenario: ScenarioLike = "mc_robust_box50",
    *,
    arms: Optional[int] = None,
    seed: Optional[int] = None,
    backend: Optional[str] = None,
    precision: Optional[str] = None,
    design: Optional[Mapping[str, Iterable[float]]] = None,
    design_zip: bool = False,
    threads: Optional[int] = None,
    progress: bool = True,
    t_end: Optional[float] = None,
    dt: Optional[float] = None,
    box_scale: Optional[float] = None,
    check_dt: Optional[int] = None,
    batch_size: Optional[int] = None,
    adapter: Optional[str] = None,
    out: Optional[PathLike] = None,
    force: bool = False,
    resume: bool = False,
) -> pa.Table:
    """``rled sweep``: a Monte Carlo sweep of the scenario's uncertainty box,
    one row of statistics per arm, with the theory's predictions. Defaults
    are the command line's: the scenario's arm count and seed, the CPU, f64
    there (f32 on the GPU). ``design`` is a design sweep, e.g.
    ``{"eps_l": [0.1, 1, 10]}``. With ``out`` the results file is kept
    there, as the command line writes it; otherwise nothing is left on
    disk. A run whose dt/2 check fails still returns its table, with an
    ``UnconvergedWarning``."""
    s = _scenario(scenario)
    with _Workspace(out, "sweep.arrow") as w:
        args = ["sweep", s._argument(w.folder), "--out", str(w.out)]
        _flag(args, "--arms", arms)
        _common(args, seed, t_end, dt, box_scale, threads, precision, backend, adapter, force, resume)
        _design_flags(args, design, design_zip)
        _flag(args, "--check-dt", check_dt)
        _flag(args, "--batch-size", batch_size)
        status, _, messages = run_command(args, progress)
        _warn_for(status, messages)
        return read(w.out)


def simulate(
    scenario: ScenarioLike = "paper_fig2",
    *,
    t_end: Optional[float] = None,
    dt: Optional[float] = None,
    box_scale: Optional[float] = None,
    save_every: Optional[int] = None,
    out: Optional[PathLike] = None,
    plots: bool = False,
) -> pa.Table:
    """``rled simulate``: the scenario's single arm, its trajectory (time,
    states, errors, control, the monitoring) as a table. With ``out`` the
    command line's outputs (``trajectory.arrow``, the summary, with
    ``plots=True`` the figures) are kept in that folder."""
    s = _scenario(scenario)
    with _Workspace(out, "simulate") as w:
        args = ["simulate", s._argument(w.folder), "--out", str(w.out)]
        _flag(args, "--t-end", t_end)
        _flag(args, "--dt", dt)
        _flag(args, "--box-scale", box_scale)
        _flag(args, "--save-every", save_every)
        _flag(args, "--no-plots", not plots)
        status, _, messages = run_command(args, False)
        _warn_for(status, messages)
        return read(w.out / "trajectory.arrow")


def rerun(
    results: PathLike, arm: int, design: Optional[int] = None, *, save_every: Optional[int] = None, out: Optional[PathLike] = None
) -> pa.Table:
    """``rled simulate --from RESULTS --arm I``: one arm of a sweep's results
    file again, with its trajectory (its scenario, seed, step and horizon
    are the file's own; ``design`` is the design of a design sweep's arm)."""
    with _Workspace(out, "rerun") as w:
        args = ["simulate", "--from", os.fspath(results), "--arm", str(arm), "--out", str(w.out), "--no-plots"]
        _flag(args, "--design", design)
        _flag(args, "--save-every", save_every)
        status, _, messages = run_command(args, False)
        _warn_for(status, messages)
        return read(w.out / "trajectory.arrow")


def worst(
    scenario: ScenarioLike = "mc_robust_box50",
    *,
    budget: Optional[int] = None,
    objective: Optional[str] = None,
    seed: Optional[int] = None,
    backend: Optional[str] = None,
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    population: Optional[int] = None,
    t_end: Optional[float] = None,
    dt: Optional[float] = None,
    box_scale: Optional[float] = None,
    adapter: Optional[str] = None,
    out: Optional[PathLike] = None,
    force: bool = False,
    resume: bool = False,
) -> Tuple[pa.Table, Scenario]:
    """``rled worst``: a CMA-ES search of the sampled ranges for the arm that
    maximizes ``objective`` (default ``e_tail_max``), beside plain Monte
    Carlo at the same budget. Returns the search's table (one row per arm
    tried) and the worst arm found as a scenario of its own, ready for
    ``simulate``."""
    s = _scenario(scenario)
    with _Workspace(out, "worst.arrow") as w:
        args = ["worst", s._argument(w.folder), "--out", str(w.out)]
        _flag(args, "--budget", budget)
        _flag(args, "--objective", objective)
        _flag(args, "--population", population)
        _common(args, seed, t_end, dt, box_scale, threads, precision, backend, adapter, force, resume)
        _flag(args, "--no-plots", out is None)
        status, _, messages = run_command(args, progress)
        _warn_for(status, messages)
        table = read(w.out)
        # The worst arm's scenario beside the file: FILE.toml, or in a design
        # sweep one FILE-design<d>.toml per design, of which the design whose
        # arm is worst is taken.
        arm_file = w.out.with_suffix(".toml")
        if not arm_file.exists():
            objective_column = table.schema.metadata.get(b"rled.objective", b"e_tail_max").decode()
            best = max(
                (row for row in table.select(["design", objective_column]).to_pylist() if row[objective_column] is not None),
                key=lambda row: row[objective_column],
            )
            arm_file = w.out.with_name(f"{w.out.stem}-design{best['design']}.toml")
        worst_arm = Scenario.load(arm_file)
        if out is None:
            # Its text is kept; the file it was read from goes with the folder.
            worst_arm = Scenario((worst_arm.name, worst_arm.to_toml(), None, None, False))
        return table, worst_arm


def report(
    table_or_path: Union[pa.Table, PathLike, Any],
    out_dir: PathLike,
    *,
    target: Optional[str] = None,
    plots: bool = True,
) -> Path:
    """``rled report``: a sweep's results against the theory — report.md,
    report.html and the plots — into ``out_dir``. Takes a results file's
    path, or a table ``sweep`` returned: its schema carries the run record
    the report checks the rows against, so all of its rows are needed (a
    filtered table is refused with ``ValueError``). Returns the path of
    report.md."""
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="rled-") as tmp:
        if isinstance(table_or_path, (str, os.PathLike)):
            path = Path(table_or_path)
        else:
            path = Path(tmp) / "results.arrow"
            _rled.write_table(table_or_path, str(path))
        args = ["report", str(path), "--out", str(out_dir)]
        _flag(args, "--target", target)
        _flag(args, "--no-plots", not plots)
        status, _, messages = run_command(args, False)
        _warn_for(status, messages)
    return out_dir / "report.md"


def adapters() -> Dict[str, Any]:
    """What ``rled adapters`` lists: ``{"cpu": {"current", "available"},
    "adapters": [{"name", "backend", "device_type", "driver", "shader_f64",
    "max_joints_f32", "max_joints_f64"}, …]}``."""
    result: Dict[str, Any] = json.loads(_rled.adapters_json())
    return result
