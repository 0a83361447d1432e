from typing import Any, Dict, List, Sequence

Point = Sequence[float]

def three_pts_localization(rcs_coords: Any, wcs_coords: Any) -> Any: ...
def arbitrary_pts_localization(
    rcs_coords: Sequence[Point],
    wcs_coords: Sequence[Point],
    plot_results: bool = ...,
    maxiter: int = ...,
) -> List[List[float]]: ...
def three_pts_localization_with_covariance(
    rcs_coords: Any, wcs_coords: Any, sigma: float
) -> Dict[str, Any]: ...
def arbitrary_pts_localization_with_covariance(
    rcs_coords: Sequence[Point],
    wcs_coords: Sequence[Point],
    sigma: float,
    unit_m: float = ...,
) -> Dict[str, Any]: ...
