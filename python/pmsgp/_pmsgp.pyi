"""Type stubs of the extension module built from src/python (see pmsgp's docstring)."""

from os import PathLike
from typing import Any, Callable, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str
POLICIES: list[str]
DETECTORS: list[str]

def trial_seed(seed: int, trial: int) -> int:
    """The seed of trial `trial` of a run at experiment seed `seed`."""

def use_ort_provider(name: str) -> None:
    """Where this process's networks run: "auto" (default), "cpu" or "cuda"; before the first
    network loads (InputError for an unknown name or a second, different choice)."""

def ort_provider() -> Optional[str]:
    """"cpu" or "cuda" once a network has loaded, else None."""

class PmsgpError(Exception):
    """Any error of the harness, with the one-line message the CLI prints."""

class InputError(PmsgpError):
    """Bad input: a file, a key or a value, named in the message."""

class PolicyError(PmsgpError):
    """A Python policy raised: the message names the run and trial and carries the traceback."""

class InternalError(PmsgpError):
    """A bug in the harness (a panic included), not the input."""

_Path = Union[str, PathLike[str]]

class Scene:
    """A scene file with the seed, object count and mesh folder it is run with."""

    def __init__(
        self,
        path: _Path,
        *,
        seed: Optional[int] = None,
        objects: Optional[int] = None,
        mesh_dir: Optional[_Path] = None,
    ) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def objects(self) -> int: ...
    def resolved_toml(self) -> str: ...

class View:
    """One rendered view: colour, depth and the camera that saw it."""

    @property
    def rgb(self) -> npt.NDArray[np.uint8]:
        """Height x width x 3."""
    @property
    def depth(self) -> npt.NDArray[np.float32]:
        """Height x width, metres along the optical axis."""
    @property
    def region(self) -> tuple[int, int, int, int]:
        """(x, y, width, height) of the full image this view covers."""
    @property
    def exact(self) -> bool: ...
    @property
    def intrinsics(self) -> npt.NDArray[np.float64]:
        """The 3 x 3 pinhole matrix of the full image."""
    @property
    def world_from_camera(self) -> npt.NDArray[np.float64]:
        """4 x 4; camera x right, y down, z along the view."""

class ImageGrasp:
    """A top-down grasp as an image rectangle in the full image's pixels."""

    def __init__(
        self,
        x: float,
        y: float,
        width: float,
        angle: float,
        *,
        height: Optional[float] = None,
        quality: float = 1.0,
    ) -> None: ...
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def width(self) -> float:
        """The jaws' opening along the closing direction, pixels."""
    @property
    def angle(self) -> float:
        """The closing direction, radians from image x towards image y (down)."""
    @property
    def height(self) -> float: ...
    @property
    def quality(self) -> float: ...

class Outcome:
    """What one grasp did."""

    @property
    def success(self) -> bool: ...
    @property
    def cause(self) -> Optional[str]: ...
    @property
    def mechanism(self) -> Optional[str]: ...
    @property
    def target(self) -> Optional[int]: ...
    @property
    def lifted(self) -> list[int]: ...
    @property
    def held(self) -> list[int]: ...
    @property
    def objects_left(self) -> list[int]: ...
    @property
    def command(self) -> Optional[tuple[float, float, float, float, float]]:
        """(x, y, z, opening, yaw) in metres and radians."""
    @property
    def stopped_short(self) -> float: ...

class Pile:
    """A settled pile of a scene, ready for its first attempt."""

    def __init__(
        self,
        scene: Scene,
        *,
        trial: Optional[int] = None,
        renderer: str = "auto",
        cache_dir: Optional[_Path] = None,
    ) -> None: ...
    @property
    def seed(self) -> int: ...
    @property
    def attempt_cap(self) -> int: ...
    @property
    def ids(self) -> list[int]: ...
    @property
    def renderer(self) -> str: ...
    def true_positions(self) -> list[tuple[int, tuple[float, float, float]]]:
        """Ground truth: for oracles, tests and bookkeeping only."""
    def observe(
        self,
        x: Optional[float] = None,
        y: Optional[float] = None,
        *,
        pose: Optional[npt.NDArray[np.float64]] = None,
        exact: bool = False,
    ) -> View: ...
    def execute(self, grasp: ImageGrasp, view: View) -> Outcome: ...
    def execute_world(self, x: float, y: float, z: float, yaw: float, opening: float) -> Outcome: ...

class Observation:
    """What a policy sees during one attempt; valid only during the call it is handed to."""

    def render(self, region: Optional[tuple[int, int, int, int]] = None) -> View: ...
    def move_camera_to(self, x: float, y: float) -> None: ...
    def aim_at(self, x: int, y: int) -> None:
        """The pixel of the current image the plan works on: a plan that then finds no grasp
        counts against the object there."""
    @property
    def camera_position(self) -> tuple[float, float, float]: ...
    @property
    def seed(self) -> int: ...
    @property
    def attempt(self) -> int: ...
    @property
    def gripper(self) -> dict[str, float]: ...
    def ground_truth_ids(self) -> npt.NDArray[np.uint32]:
        """Oracles only."""

PolicyFn = Callable[[Observation], Optional[ImageGrasp]]

class Policy:
    """A Python callable as a named policy."""

    def __init__(self, callable: PolicyFn, *, name: str = "python", oracle: bool = False) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def oracle(self) -> bool: ...
    def __call__(self, observation: Observation) -> Optional[ImageGrasp]: ...

class BuiltinPolicy:
    """A built-in policy by its registry name (POLICIES)."""

    def __init__(
        self,
        name: str,
        *,
        segmenter: Optional[str] = None,
        detector: Optional[str] = None,
        detector_model: Optional[_Path] = None,
        sam_encoder: Optional[_Path] = None,
        sam_decoder: Optional[_Path] = None,
        crop: Optional[int] = None,
    ) -> None: ...
    @property
    def name(self) -> str: ...
    def plan(self, observation: Observation) -> Optional[ImageGrasp]: ...

class Detector:
    """A built-in grasp detector (DETECTORS) on a square crop."""

    def __init__(self, name: str = "antipodal", *, model: Optional[_Path] = None) -> None: ...
    @property
    def name(self) -> str: ...
    def maps(
        self, rgb: npt.NDArray[np.uint8], depth: npt.NDArray[np.float32], fx: float
    ) -> dict[str, npt.NDArray[np.float32]]:
        """quality, angle and width, each size x size."""
    def candidates(
        self, rgb: npt.NDArray[np.uint8], depth: npt.NDArray[np.float32], fx: float
    ) -> list[ImageGrasp]:
        """Best first, in the crop's pixels."""

DetectorFn = Callable[
    [npt.NDArray[np.uint8], npt.NDArray[np.float32], float], dict[str, npt.ArrayLike]
]

def accuracy(
    dataset: _Path,
    detector: Union[Detector, DetectorFn],
    *,
    split: str = "test",
    depth: str = "stereo",
    include_empty: bool = False,
    name: Optional[str] = None,
) -> dict[str, Any]:
    """The paper's detection accuracy (Acc) of a detector on a split of a `pmsgp dataset`
    folder, by the rule `pmsgp accuracy` and Table I use: a built-in Detector, or a callable
    (rgb, depth, fx) returning {"quality", "angle", "width"} as Detector.maps does. The result
    is `pmsgp accuracy --json`'s (`acc`: k, n, value, ci95). An exception the callable raises
    propagates as it is."""

def run(
    scene: Union[Scene, _Path],
    policy: Union[str, BuiltinPolicy, Policy, PolicyFn],
    *,
    out: _Path,
    trials: int = 1,
    resume: bool = False,
    resume_any_build: bool = False,
    renderer: str = "auto",
    segmenter: Optional[str] = None,
    detector: Optional[str] = None,
    detector_model: Optional[_Path] = None,
    progress: bool = False,
    cache_dir: Optional[_Path] = None,
    debug_dir: Optional[_Path] = None,
) -> dict[str, Any]:
    """Runs trials by the paper's protocol into `out`; returns summary.json's metrics.
    `debug_dir` gets a picture of every plan of pmsgp and its ablations. `resume=True` carries
    an interrupted run on; `resume_any_build=True` also when another build made its trials."""
