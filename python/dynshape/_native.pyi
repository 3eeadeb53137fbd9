"""Type stubs of the extension module `dynshape._native` (crates/dynshape-py). Use the `dynshape`
package instead: these functions take a scenario as (origin, TOML text, overrides) and return the
JSON text of the matching `dynshape <command> --json`."""

from typing import Any, Callable, List, Optional, Tuple

ProgressCallback = Optional[Callable[[str, int, int], Any]]

def builtins() -> List[str]: ...
def read_source(source: str, builtin_only: bool) -> Tuple[str, str]: ...
def resolve(origin: str, text: str, overrides: List[str]) -> str: ...
def check(origin: str, text: str, overrides: List[str]) -> None: ...
def json_to_toml(origin: str, json: str) -> str: ...
def analyze(origin: str, text: str, overrides: List[str], out: Optional[str] = None) -> str: ...
def simulate(
    origin: str,
    text: str,
    overrides: List[str],
    out: Optional[str] = None,
    progress: ProgressCallback = None,
    write_runs: Optional[str] = None,
) -> Tuple[Optional[str], Optional[str]]: ...
def robustness(
    origin: str,
    text: str,
    overrides: List[str],
    draws: Optional[int] = None,
    seed: Optional[int] = None,
    out: Optional[str] = None,
    progress: ProgressCallback = None,
) -> str: ...
def condition_map(
    origin: str,
    text: str,
    overrides: List[str],
    x: str,
    x_range: str,
    y: str,
    y_range: str,
    out: Optional[str] = None,
    progress: ProgressCallback = None,
) -> str: ...
def plan(
    origin: str,
    text: str,
    overrides: List[str],
    top: Optional[int] = None,
    paper_literal: bool = False,
    refine: Tuple[bool, Optional[int]] = (False, None),
    budget: Optional[str] = None,
    out: Optional[str] = None,
    progress: ProgressCallback = None,
) -> str: ...
def plan_shard(
    origin: str,
    text: str,
    overrides: List[str],
    index: int,
    count: int,
    top: Optional[int] = None,
    paper_literal: bool = False,
    refine: Tuple[bool, Optional[int]] = (False, None),
    budget: Optional[str] = None,
    progress: ProgressCallback = None,
) -> str: ...
def merge_shards(shards: List[str]) -> str: ...
def matrices(origin: str, text: str, overrides: List[str]) -> Tuple[Optional[str], str]: ...
def _sleep_steps(seconds: float, progress: ProgressCallback = None) -> int: ...
def export_builtin(name: str, dir: str) -> Tuple[str, List[str]]: ...
def version() -> str: ...
