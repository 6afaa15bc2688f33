"""The compiled extension (Rust, PyO3). Its functions take a spec as a
path and optional TOML text, and most return ``(ok, json)``: ``ok`` false
means the JSON is a spec error (``message``, ``problems``). The public
functions of :mod:`topocert` wrap these."""

from typing import Any, Callable, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class InputError(ValueError): ...
class FileError(OSError): ...

def load_spec(
    path: str,
    text: Optional[str] = None,
    cell: Optional[float] = None,
    max_cells: Optional[int] = None,
    max_vertices: Optional[int] = None,
    max_steps: Optional[int] = None,
) -> Tuple[bool, str]: ...
def verify(
    path: str,
    text: Optional[str] = None,
    cell: Optional[float] = None,
    max_cells: Optional[int] = None,
    max_vertices: Optional[int] = None,
    max_steps: Optional[int] = None,
    max_classes: int = 64,
    starts: int = 21,
    cert: Optional[str] = None,
) -> Tuple[bool, str]: ...
def check(cert: str) -> str: ...
def prove(
    path: str,
    policy: str,
    max_depth: int = 18,
    time_limit: Optional[float] = None,
    cert: Optional[str] = None,
    pieces: Optional[str] = None,
) -> str: ...
def falsify(
    path: str,
    text: Optional[str],
    policy: Callable[[npt.NDArray[np.float32]], Any],
    starts: int = 1001,
    tol: float = 1e-9,
    modes: Optional[int] = None,
) -> Tuple[bool, str]: ...
def scene_rgb(
    path: str,
    text: Optional[str],
    trail: npt.NDArray[np.float64],
    w: int = 480,
    h: int = 360,
) -> npt.NDArray[np.uint8]: ...
def shipped_specs() -> List[Tuple[str, str]]: ...

class VecSim:
    num_envs: int
    obs_dim: int
    act_dim: int
    dt: float
    env: str
    def __init__(
        self, path: str, text: Optional[str] = None, num_envs: int = 1, reward_mode: str = "train"
    ) -> None: ...
    def start_refusal(self, start: Sequence[float], off_init: bool = False) -> Optional[str]: ...
    def reset(
        self,
        i: Optional[int] = None,
        seed: Optional[int] = None,
        start: Optional[Sequence[float]] = None,
        off_init: bool = False,
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.float64], autoreset: bool = True
    ) -> Tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float32],
    ]: ...
    def positions(self) -> npt.NDArray[np.float64]: ...
