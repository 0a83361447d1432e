from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Union

class SolveError(ValueError): ...

class ProblemError(ValueError):
    kind: Optional[str]
    field: Optional[str]
    point: Optional[int]
    def __init__(
        self,
        message: str,
        kind: Optional[str] = ...,
        field: Optional[str] = ...,
        point: Optional[int] = ...,
    ) -> None: ...

def solve(problem: Dict[str, Any]) -> Dict[str, Any]: ...
def solve_arrays(
    robot: Any,
    polar: Any = ...,
    station: Any = ...,
    *,
    instrument: Union[str, Dict[str, float]] = ...,
    method: str = ...,
    point_sigma_mm: float = ...,
    targets: Any = ...,
    reject_blunders: bool = ...,
) -> Dict[str, Any]: ...
def plan(site: Dict[str, Any]) -> Dict[str, Any]: ...
def read_gsi(path: Union[str, "PathLike[str]"]) -> List[Dict[str, Any]]: ...
