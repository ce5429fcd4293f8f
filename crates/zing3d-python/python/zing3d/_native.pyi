# Type stubs of the extension module zing3d._native (the Rust half of the package). Users call the
# Python API in zing3d/__init__.py, which wraps these.
from typing import Union, Callable, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

def build(
    dataset: str,
    out: str,
    vlm: Optional[str] = None,
    chunk: int = 10,
    stride: int = 1,
    start: int = 0,
    end: Optional[int] = None,
    max_frames: Optional[int] = None,
    lenient: bool = False,
    format: Optional[str] = None,
    grounding: Optional[str] = None,
    mapping_config: Optional[str] = None,
    resume: bool = False,
    viewer: bool = True,
    base_url: Optional[str] = None,
    model: Optional[str] = None,
    concurrency: Optional[int] = None,
    no_cache: bool = False,
    vlm_config: Optional[str] = None,
    sim_noise: float = 1.0,
    sim_seed: int = 0,
    progress: Optional[Callable[[str, int, int, bool], None]] = None,
    bag: Optional[str] = None,
    frames_per_call: Optional[Union[int, str]] = None,
    max_image_side: Optional[Union[int, str]] = None,
    from_graph: Optional[str] = None,
) -> Tuple[Graph, str]: ...
def synth(
    out: str,
    seed: int = 1,
    rooms: int = 4,
    frames: int = 150,
    width: int = 640,
    height: int = 480,
    hfov_deg: float = 70.0,
    depth_noise: bool = True,
    progress: Optional[Callable[[int, int], None]] = None,
    floors: int = 1,
    door_widths: Tuple[float, float] = (0.9, 0.9),
    open_plan: bool = False,
) -> str: ...

class Graph:
    @staticmethod
    def load(path: str) -> Graph: ...
    @staticmethod
    def from_json(text: str) -> Graph: ...
    def to_json(self, clouds: bool = False, pretty: bool = False) -> str: ...
    def save(self, path: str) -> None: ...
    def export(self, format: str, path: str, include_contradicted: bool = False, original_colors: bool = False) -> None: ...
    def node_link(self, include_contradicted: bool = False) -> str: ...
    def viewer_html(self) -> str: ...
    def points(self, object_id: int) -> npt.NDArray[np.float32]: ...
    def colors(self, object_id: int) -> Optional[npt.NDArray[np.uint8]]: ...
    @property
    def has_map(self) -> bool: ...
    @property
    def no_map(self) -> Optional[str]: ...
    def query(
        self,
        text: str,
        pose: Optional[Sequence[float]] = None,
        max: int = 8,
        robot_radius: Optional[float] = None,
        vlm: Optional[str] = None,
        sim_dataset: Optional[str] = None,
        sim_noise: float = 1.0,
        sim_seed: int = 0,
    ) -> str: ...
    def evaluate_truth(self, truth: str, sim_chunk_precision: Optional[float] = None) -> str: ...
    def evaluate_inventory(self, inventory: str) -> str: ...
    def __len__(self) -> int: ...

class Mapper:
    def __init__(
        self,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width: int,
        height: int,
        world_up: Optional[Sequence[float]] = None,
        vlm: Optional[str] = None,
        chunk: int = 10,
        grounding: Optional[str] = None,
        mapping_config: Optional[str] = None,
        sim_dataset: Optional[str] = None,
        sim_noise: float = 1.0,
        sim_seed: int = 0,
        base_url: Optional[str] = None,
        model: Optional[str] = None,
        concurrency: Optional[int] = None,
        no_cache: bool = False,
        vlm_config: Optional[str] = None,
        max_queued_chunks: int = 2,
        frames_per_call: Union[int, str, None] = None,
    ) -> None: ...
    def add_frame(
        self,
        color: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32] | npt.NDArray[np.uint16],
        world_from_camera: npt.NDArray[np.float64],
        depth_scale: Optional[float] = None,
        timestamp: Optional[float] = None,
        name: Optional[str] = None,
    ) -> List[str]: ...
    def finish(self) -> List[str]: ...
    def wait(self) -> None: ...
    def graph(self) -> Graph: ...
    def records(self) -> List[str]: ...
    @property
    def frames_added(self) -> int: ...
    @property
    def chunks_in_flight(self) -> int: ...
    @property
    def frames_pending(self) -> int: ...

class Dataset:
    def __init__(
        self,
        path: str,
        format: Optional[str] = None,
        stride: int = 1,
        start: int = 0,
        end: Optional[int] = None,
        max_frames: Optional[int] = None,
        lenient: bool = False,
        bag: Optional[str] = None,
    ) -> None: ...
    def __len__(self) -> int: ...
    def info(self) -> str: ...
    def frame(self, index: int) -> dict: ...
