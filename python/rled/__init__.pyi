# Type stubs of the rled package (rled/__init__.py); checked by
# python/tests/test_types.py with mypy.
import os
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import pyarrow as pa

__version__: str

PathLike = Union[str, os.PathLike[str]]

class RunWarning(RuntimeWarning): ...
class UnconvergedWarning(RunWarning): ...

class Scenario:
    @classmethod
    def load(cls, path_or_builtin_name: PathLike) -> Scenario: ...
    @classmethod
    def from_toml(cls, text: str) -> Scenario: ...
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> Optional[Path]: ...
    @property
    def is_builtin(self) -> bool: ...
    def to_toml(self) -> str: ...
    def with_(self, **overrides: Any) -> Scenario: ...

ScenarioLike = Union[Scenario, str, os.PathLike[str]]

def run_command(args: Sequence[str], progress: bool = ...) -> Tuple[int, str, List[str]]: ...
def read(path: PathLike) -> pa.Table: ...
def sweep(
    scenario: ScenarioLike = ...,
    *,
    arms: Optional[int] = ...,
    seed: Optional[int] = ...,
    backend: Optional[str] = ...,
    precision: Optional[str] = ...,
    design: Optional[Mapping[str, Iterable[float]]] = ...,
    design_zip: bool = ...,
    threads: Optional[int] = ...,
    progress: bool = ...,
    t_end: Optional[float] = ...,
    dt: Optional[float] = ...,
    box_scale: Optional[float] = ...,
    check_dt: Optional[int] = ...,
    batch_size: Optional[int] = ...,
    adapter: Optional[str] = ...,
    out: Optional[PathLike] = ...,
    force: bool = ...,
    resume: bool = ...,
) -> pa.Table: ...
def simulate(
    scenario: ScenarioLike = ...,
    *,
    t_end: Optional[float] = ...,
    dt: Optional[float] = ...,
    box_scale: Optional[float] = ...,
    save_every: Optional[int] = ...,
    out: Optional[PathLike] = ...,
    plots: bool = ...,
) -> pa.Table: ...
def rerun(
    results: PathLike, arm: int, design: Optional[int] = ..., *, save_every: Optional[int] = ..., out: Optional[PathLike] = ...
) -> pa.Table: ...
def worst(
    scenario: ScenarioLike = ...,
    *,
    budget: Optional[int] = ...,
    objective: Optional[str] = ...,
    seed: Optional[int] = ...,
    backend: Optional[str] = ...,
    precision: Optional[str] = ...,
    threads: Optional[int] = ...,
    progress: bool = ...,
    population: Optional[int] = ...,
    t_end: Optional[float] = ...,
    dt: Optional[float] = ...,
    box_scale: Optional[float] = ...,
    adapter: Optional[str] = ...,
    out: Optional[PathLike] = ...,
    force: bool = ...,
    resume: bool = ...,
) -> Tuple[pa.Table, Scenario]: ...
def report(table_or_path: Union[pa.Table, PathLike, Any], out_dir: PathLike, *, target: Optional[str] = ..., plots: bool = ...) -> Path: ...
def adapters() -> Dict[str, Any]: ...
