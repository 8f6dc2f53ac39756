"""Type stubs of the Rust extension module (re-exported by ``activetouch``)."""

from os import PathLike
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_EPSILON: float
DEFAULT_N_BINS: int

_Path = Union[str, PathLike]
_Taps = Union[npt.NDArray[np.float32], npt.NDArray[np.float64]]
_Dataset = Union[_Path, dict]

class HistogramModel:
    """The histogram likelihood model (manipulation eq. 3, exploration eq. 7)."""

    @staticmethod
    def train(
        taps: _Taps,
        location_index: npt.ArrayLike,
        identity_index: npt.ArrayLike,
        locations_mm: npt.ArrayLike,
        identities_deg: npt.ArrayLike,
        bins: int = 100,
        epsilon: float = ...,
    ) -> "HistogramModel": ...
    @staticmethod
    def load(path: _Path) -> "HistogramModel": ...
    def save(self, path: _Path) -> None: ...
    def log_likelihood(self, taps: _Taps) -> npt.NDArray[np.float64]:
        """[n_samples, n_dims] → [n_locations, n_identities]; [n, n_samples, n_dims] → [n, n_locations, n_identities]."""
    @property
    def n_dims(self) -> int: ...
    @property
    def n_samples(self) -> int: ...
    @property
    def n_bins(self) -> int: ...
    @property
    def epsilon(self) -> float: ...
    @property
    def n_locations(self) -> int: ...
    @property
    def n_identities(self) -> int: ...
    @property
    def locations_mm(self) -> npt.NDArray[np.float64]: ...
    @property
    def identities_deg(self) -> npt.NDArray[np.float64]: ...

class Belief:
    """P(location, identity | taps); finite and summing to 1 after every operation."""

    @staticmethod
    def uniform(
        model_or_locations_mm: Union[HistogramModel, npt.ArrayLike],
        identities_deg: Optional[npt.ArrayLike] = None,
    ) -> "Belief": ...
    @staticmethod
    def visual_gaussian(
        model_or_locations_mm: Union[HistogramModel, npt.ArrayLike],
        identities_deg: Optional[npt.ArrayLike] = None,
        *,
        location_mm: float,
        angle_deg: float,
        sigma: float,
    ) -> "Belief": ...
    @staticmethod
    def power_law(previous: "Belief", alpha: float) -> "Belief": ...
    def temper(self, alpha: float) -> None: ...
    def update(self, loglik: npt.NDArray[np.float64]) -> None: ...
    @property
    def probabilities(self) -> npt.NDArray[np.float64]: ...
    def location_marginal(self) -> npt.NDArray[np.float64]: ...
    def identity_marginal(self) -> npt.NDArray[np.float64]: ...
    def map(self) -> Tuple[int, int]: ...
    def location_estimate(self) -> int: ...
    def identity_estimate(self) -> int: ...
    def decided(self, threshold: float) -> Optional[dict]: ...
    def shift(self, delta: int, fill: str = "uniform") -> float: ...
    def copy(self) -> "Belief": ...
    @property
    def n_locations(self) -> int: ...
    @property
    def n_identities(self) -> int: ...
    @property
    def locations_mm(self) -> npt.NDArray[np.float64]: ...
    @property
    def identities_deg(self) -> npt.NDArray[np.float64]: ...

class EdgeFollowSim:
    """The edge-following world stepped tap by tap (the Rust side of activetouch.gym)."""

    def __init__(
        self,
        sensor: str = "tactip-edge",
        object: str = "disk:radius=20",
        loss_distance_mm: Optional[float] = None,
        robot_noise_mm: float = 0.0,
    ) -> None: ...
    def reset(self, seed: int) -> Tuple[npt.NDArray[np.float32], dict]: ...
    def step(self, radial_mm: float, tangential_mm: float) -> Tuple[npt.NDArray[np.float32], dict]: ...
    @property
    def n_samples(self) -> int: ...
    @property
    def n_dims(self) -> int: ...
    @property
    def perimeter_mm(self) -> float: ...
    @property
    def loss_distance_mm(self) -> float: ...
    @property
    def outline_mm(self) -> list: ...

def load_dataset(path: _Path) -> dict: ...
def save_dataset(path: _Path, dataset: dict) -> None: ...
def simulate_dataset(
    sensor: str,
    split: str,
    seed: int = 0,
    *,
    repeats: Optional[int] = None,
    angles: Optional[int] = None,
    location_stride: int = 1,
    samples: Optional[int] = None,
) -> dict: ...
def validate(
    model: Union[HistogramModel, _Path],
    dataset: _Dataset,
    mode: str,
    thresholds: Sequence[float],
    iterations: int = 10000,
    seed: int = 0,
    *,
    target_location_mm: Optional[float] = None,
    max_taps: int = 200,
) -> dict: ...
def follow(
    object: str,
    robot: str = "sim",
    sensor: str = "tactip-edge",
    seed: int = 0,
    *,
    policy: Optional[str] = None,
    gain: float = 1.0,
    threshold: Optional[float] = None,
    start_mm: Optional[Tuple[float, float]] = None,
    model: Union[HistogramModel, _Path, None] = None,
    max_taps: int = 4000,
    robot_noise_mm: float = 0.0,
    work_object_mm: Tuple[float, float, float] = (400.0, 0.0, 100.0),
) -> dict: ...
def default_edge_model(sensor: str) -> HistogramModel: ...
def rust_likelihood_seconds(
    model: HistogramModel, tap: _Taps, batch: _Taps, repeats: int
) -> Tuple[float, float]: ...
