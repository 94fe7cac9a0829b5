"""Type stubs of the tics module; `run`'s keywords are the core's table of parameters
(src/config/parameters.rs), which tests/python/test_module.py holds these stubs to."""

import os
from typing import Any, NamedTuple, Optional, Union

import pyarrow as pa

__version__: str
PARAMETERS: list[dict[str, Any]]

class Frames(NamedTuple):
    sessions: Any
    curves: Any
    summary: Any

class Results(NamedTuple):
    sessions: Any
    curves: Any

class Result:
    sessions: pa.Table
    curves: pa.Table
    summary: pa.Table
    episodes: Optional[pa.Table]
    snapshots: Optional[pa.Table]
    domain: str
    session_steps: int
    wall_seconds: float
    session_steps_per_second: float
    lane_utilisation: float
    engine: str
    threads: int
    diverged: int
    ci: Optional[float]
    def to_polars(self) -> Frames: ...

def run(
    *,
    domain: str = "sorting",
    map: Optional[Union[str, os.PathLike[str]]] = None,
    model: str = "FB+PU",
    decision: str = "arbitrate",
    sessions: int = 1000,
    episodes: int = 1000,
    max_steps: int = 1000,
    instruction_rate: float = 1.0,
    instruction_error: float = 0.0,
    feedback_rate: float = 1.0,
    feedback_error: float = 0.0,
    gamma: float = 0.9,
    alpha: float = 0.1,
    beta: float = 0.1,
    epsilon: float = 0.1,
    epsilon_decay: float = 0.001,
    stable_episodes: int = 100,
    horizon: Optional[int] = None,
    convergence: str = "window",
    behaviour: str = "off",
    protocol: str = "transparent",
    ask_below: float = 0.5,
    signals_per_action: int = 1,
    signal_choice: str = "uniform",
    teacher_policy: str = "preferred",
    contingency: str = "counts",
    feedback_update: str = "direct",
    representation: str = "small",
    learner: str = "tics",
    q_rate: float = 0.3,
    shaping_rate: float = 0.3,
    ties: str = "random",
    seed: int = 0,
    engine: str = "batch",
    threads: int = 0,
    ci: Optional[float] = None,
    progress: Optional[bool] = None,
    record_episodes: bool = False,
    snapshot_episodes: Optional[list[int]] = None,
    snapshot_sessions: Optional[int] = None,
) -> Result: ...
def sweep(
    path: Union[str, os.PathLike[str]],
    out: Optional[Union[str, os.PathLike[str]]] = None,
    shard: Optional[str] = None,
    *,
    threads: int = 0,
    force: bool = False,
    progress: Optional[bool] = None,
) -> Results: ...
def report(
    dir: Union[str, os.PathLike[str]],
    format: str = "table",
    *,
    percentile: float = 99.0,
    skip_bad: bool = False,
    allow_mixed: bool = False,
    ci: Optional[float] = None,
    behaviour: bool = False,
) -> str: ...
def read(dir: Union[str, os.PathLike[str]], *, allow_mixed: bool = False) -> Results: ...
