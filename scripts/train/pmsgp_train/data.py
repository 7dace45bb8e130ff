"""The dataset `pmsgp dataset` writes, read into network inputs, training targets and ground truth.

Layout (Jacquard's, so the public GR-ConvNet/GG-CNN loaders also read it):
`DIR/manifest.csv` (columns read by name: id, group, split, size; others kept as strings) and per
row `DIR/<group>/<id>_{RGB.png, perfect_depth.tiff, stereo_depth.tiff, mask.png, grasps.txt}`.

Conventions:
- Pixel coordinates are skimage's index coordinates: x = column (right), y = row (down).
- grasps.txt holds `x;y;theta;opening;jaw_size`, theta in degrees in Jacquard's convention: the
  closing axis runs along (cos theta, sin theta) in (x right, y down), turning from +x towards +y.
  GR-ConvNet's angle, which the targets and the metric use, is anticlockwise as the image is
  seen: `a = -theta` (its Jacquard loader's `angle = -theta / 180 * pi`).
- The input tensor is the harness's (src/detect/grconvnet.rs `input_tensor`), built in the
  harness's order: the image is resized to 224 first (bilinear, as `HomeCrop` resizes raw colour
  and depth with the image crate's Triangle filter; PIL's BILINEAR is the same antialiased
  triangle filter), then pixels without depth take the farthest valid depth, then
  `clip(d - mean(d), -1, 1)` in metres and RGB `/255` minus one mean over all three channels.
  Augmentation (rotation, zoom) comes between resize and normalisation, so the network always
  sees a view normalised over itself, as the harness normalises every crop it runs.
  The public loader normalises depth before zooming; that is a deliberate deviation.

No global RNG: augmentation parameters come from a `numpy.random.Generator` the caller seeds.
"""

from __future__ import annotations

import csv
import hashlib
import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np
import tifffile

# A truncated TIFF makes tifffile log a warning and read as an empty array; `load_raw` names the
# file in its own one-line error, so the library's line would only be noise before it.
logging.getLogger("tifffile").setLevel(logging.ERROR)
from PIL import Image
from skimage.draw import polygon

from . import SIZE, WIDTH_SCALE

DepthSource = Literal["stereo", "perfect"]
Background = Literal["keep", "white"]
SPLITS = ("train", "test", "objects")
REQUIRED_COLUMNS = ("id", "group", "split", "size")


# ---- manifest -------------------------------------------------------------------------------


@dataclass(frozen=True)
class ManifestRow:
    """One image of the manifest. Only the columns the package needs are typed; the rest stay as
    strings in `fields`, so the harness can add columns without breaking this reader."""

    id: str
    group: str
    split: str
    size: int
    fields: dict[str, str] = field(default_factory=dict, compare=False, hash=False)
    # The dataset folder the image is in (set by read_manifest), so the rows of several
    # datasets can be trained on together; None: the folder the reader is given.
    root: Path | None = field(default=None, compare=False, hash=False)

    def base(self, root: Path | str) -> Path:
        """The image's files' common prefix: `<folder>/<group>/<id>`."""
        return (self.root or Path(root)) / self.group / self.id


def read_manifest(root: Path) -> list[ManifestRow]:
    """Reads `root/manifest.csv` by column name (unknown columns ignored, order kept)."""
    path = Path(root) / "manifest.csv"
    if not path.is_file():
        raise DatasetError(f"{path}: not found: is this a `pmsgp dataset` folder?")
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in REQUIRED_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise DatasetError(f"{path}: missing column(s) {', '.join(missing)}")
        rows = []
        for n, line in enumerate(reader, 1):
            split = (line["split"] or "").strip()
            if split not in SPLITS:
                raise DatasetError(f"{path}: image {line['id']}: unknown split {split!r}")
            try:
                size = int(line["size"])
            except (TypeError, ValueError):
                raise DatasetError(f"{path}: row {n}: size {line['size']!r} is not a whole number") from None
            rows.append(
                ManifestRow(
                    id=line["id"].strip(),
                    group=line["group"].strip(),
                    split=split,
                    size=size,
                    fields={k: v for k, v in line.items() if k is not None},
                    root=Path(root),
                )
            )
    return rows


def manifest_sha256(root: Path | Sequence[Path]) -> str:
    """Hash of the manifest file, recorded with every run so a checkpoint or an Acc figure can
    be tied to the exact dataset it came from. Of several datasets trained on together: the hash
    of their manifests' hashes in order (one dataset's is its manifest's, as before)."""
    roots = [Path(root)] if isinstance(root, (str, Path)) else [Path(r) for r in root]
    shas = [hashlib.sha256((r / "manifest.csv").read_bytes()).hexdigest() for r in roots]
    return shas[0] if len(shas) == 1 else hashlib.sha256("\n".join(shas).encode()).hexdigest()


def rows_of_split(rows: Sequence[ManifestRow], split: str) -> list[ManifestRow]:
    return [r for r in rows if r.split == split]


# ---- grasps ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Grasp:
    """A grasp rectangle as grasps.txt stores it: centre (x, y) in pixels, `theta_deg` in
    Jacquard's convention, `opening` along the closing axis and `jaw` across it, in pixels."""

    x: float
    y: float
    theta_deg: float
    opening: float
    jaw: float

    @property
    def gr_angle(self) -> float:
        """GR-ConvNet's angle (radians, anticlockwise as seen, wrapped to [-pi/2, pi/2)): the
        value its targets hold and its metric compares."""
        a = -math.radians(self.theta_deg)
        return (a + math.pi / 2) % math.pi - math.pi / 2

    def corners(self, along: float | None = None) -> np.ndarray:
        """The rectangle's four corners as (row, col), convex order. `along` overrides the
        extent along the closing axis (the compact polygon uses opening / 3)."""
        return rectangle_corners(self.x, self.y, self.gr_angle, self.opening if along is None else along, self.jaw)

    def scaled(self, s: float) -> "Grasp":
        return replace(self, x=self.x * s, y=self.y * s, opening=self.opening * s, jaw=self.jaw * s)


def rectangle_corners(x: float, y: float, gr_angle: float, length: float, jaw: float) -> np.ndarray:
    """Corners (row, col) of a rectangle centred at (x, y) whose `length` runs along
    (cos a, -sin a) in (x right, y down), i.e. GR-ConvNet's `Grasp.as_gr` geometry."""
    ux, uy = math.cos(gr_angle), -math.sin(gr_angle)
    vx, vy = -uy, ux
    hl, hj = length / 2.0, jaw / 2.0
    pts = []
    for s1, s2 in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        px = x + s1 * hl * ux + s2 * hj * vx
        py = y + s1 * hl * uy + s2 * hj * vy
        pts.append((py, px))
    return np.array(pts, dtype=np.float64)


class DatasetError(ValueError):
    """A dataset file that is missing or malformed; the message starts with the file's path.
    The command-line entry points print it on one line and exit with status 2."""


def parse_grasps(text: str, file: str | Path = "grasps.txt") -> list[Grasp]:
    """Parses grasps.txt; blank lines are skipped, anything else malformed (a wrong field count,
    a field that is not a finite number) is an error naming `file` and the line (a silently
    dropped grasp would bias the ground truth)."""
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        parts = line.split(";")
        if len(parts) != 5:
            raise DatasetError(f"{file}: line {n}: expected x;y;theta;opening;jaw_size, got {line!r}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise DatasetError(f"{file}: line {n}: {line!r}: not five numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise DatasetError(f"{file}: line {n}: {line!r}: not a finite number")
        out.append(Grasp(*values))
    return out


def _read(path: Path, what: str, reader: Any) -> np.ndarray:
    """`reader(path)` as an array, any failure (missing, truncated, not an image) a DatasetError."""
    if not path.is_file():
        raise DatasetError(f"{path}: missing ({what})")
    try:
        return np.asarray(reader(path))
    except Exception as e:  # PIL and tifffile raise many kinds; each is the file's fault here
        raise DatasetError(f"{path}: cannot read {what}: {e}") from None


def _png(mode: str) -> Any:
    def read(path: Path) -> Any:
        with Image.open(path) as img:
            return img.convert(mode)

    return read


# Every image of a dataset has these besides its depth (the harness writes all of them).
REQUIRED = ("RGB.png", "mask.png", "grasps.txt")


def check_files(root: Path, rows: Sequence[ManifestRow], depth: DepthSource = "stereo") -> None:
    """Every file the rows need exists: a missing one fails before any training or scoring,
    naming it, rather than hours into an epoch."""
    for row in rows:
        base = row.base(root)
        for suffix in (*REQUIRED, f"{depth}_depth.tiff"):
            f = Path(f"{base}_{suffix}")
            if not f.is_file():
                raise DatasetError(f"{f}: missing (image {row.id} of the manifest)")


def format_grasps(grasps: Sequence[Grasp]) -> str:
    """The inverse of `parse_grasps` (used by the tests' fixture, as the harness writes)."""
    return "".join(f"{g.x:.2f};{g.y:.2f};{g.theta_deg:.2f};{g.opening:.2f};{g.jaw:.2f}\n" for g in grasps)


# ---- images ---------------------------------------------------------------------------------


@dataclass
class RawImage:
    """One image at the network's side (224), before augmentation and normalisation."""

    id: str
    rgb: np.ndarray  # H x W x 3 uint8
    depth: np.ndarray  # H x W float32 metres, 0 = no depth
    grasps: list[Grasp]
    # H x W bool: pixels of visible objects no candidate was tried on (`_ignore.png`), left out
    # of the loss; None where the image has no such file (datasets made before it).
    ignore: np.ndarray | None = None


def resize_rgb(rgb: np.ndarray, side: int) -> np.ndarray:
    if rgb.shape[0] == side and rgb.shape[1] == side:
        return rgb
    return np.asarray(Image.fromarray(rgb).resize((side, side), Image.Resampling.BILINEAR))


def resize_depth(depth: np.ndarray, side: int) -> np.ndarray:
    """Bilinear on the raw depth, holes (0) included, as the harness resizes before it fills."""
    if depth.shape[0] == side and depth.shape[1] == side:
        return depth
    img = Image.fromarray(np.ascontiguousarray(depth, dtype=np.float32))
    return np.asarray(img.resize((side, side), Image.Resampling.BILINEAR), dtype=np.float32)


def resize_mask(mask: np.ndarray, side: int) -> np.ndarray:
    """Nearest-neighbour, so a pixel is ignored or not, never half."""
    if mask.shape[0] == side and mask.shape[1] == side:
        return mask
    img = Image.fromarray(mask.astype(np.uint8) * 255)
    return np.asarray(img.resize((side, side), Image.Resampling.NEAREST)) > 127


def load_raw(
    root: Path,
    row: ManifestRow,
    depth: DepthSource = "stereo",
    background: Background = "keep",
    side: int = SIZE,
) -> RawImage:
    """Reads one image's files and brings them to `side`, grasps scaled by side / size (a plain
    scale, as the harness's `HomeCrop::to_image` maps crop pixels back)."""
    base = row.base(root)
    file = lambda suffix: Path(f"{base}_{suffix}")  # noqa: E731
    rgb = _read(file("RGB.png"), "the colour image", _png("RGB"))
    d = _read(file(f"{depth}_depth.tiff"), "the depth image", tifffile.imread).astype(np.float32)
    if d.ndim == 3:
        d = d[..., 0]
    for f, shape in ((file("RGB.png"), rgb.shape[:2]), (file(f"{depth}_depth.tiff"), d.shape)):
        if tuple(shape) != (row.size, row.size):
            # A truncated TIFF reads as fewer dimensions or pixels than its header promised.
            seen = " x ".join(str(n) for n in reversed(shape)) or "no"
            raise DatasetError(f"{f}: {seen} pixels, the manifest says {row.size} square (truncated or not this image?)")
    mask = _read(file("mask.png"), "the labelled objects' mask", _png("L")) > 127
    if background == "white":
        # The paper's policy paints the RGB outside the object mask white before detection.
        rgb = np.where(mask[..., None], rgb, np.uint8(255)).astype(np.uint8)
    grasps_file = file("grasps.txt")
    if not grasps_file.is_file():
        raise DatasetError(f"{grasps_file}: missing (the image's rectangles)")
    grasps = parse_grasps(grasps_file.read_text(), grasps_file)
    ignore_file = file("ignore.png")
    ignore = None
    if ignore_file.exists():
        ignore = _read(ignore_file, "the untried objects' mask", _png("L")) > 127
        if ignore.shape != (row.size, row.size):
            raise DatasetError(f"{ignore_file}: not {row.size}x{row.size} as the manifest says")
        ignore = resize_mask(ignore, side)
    s = side / row.size
    return RawImage(
        id=row.id,
        rgb=resize_rgb(rgb, side),
        depth=resize_depth(d, side),
        grasps=[g.scaled(s) for g in grasps] if s != 1.0 else grasps,
        ignore=ignore,
    )


# ---- augmentation ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Augment:
    """`quarter_turns` anticlockwise 90-degree turns as the image is seen (np.rot90), then a
    central crop of `zoom` times the side resized back (the public code's zoom)."""

    quarter_turns: int = 0
    zoom: float = 1.0


def draw_augment(rng: np.random.Generator) -> Augment:
    """The public training augmentation: rotation from {0, 90, 180, 270} degrees and zoom from
    U(0.5, 1.0)."""
    k = int(rng.integers(0, 4))
    z = float(rng.uniform(0.5, 1.0))
    return Augment(quarter_turns=k, zoom=z)


def rotate_grasp_quarter(g: Grasp, side: int) -> Grasp:
    """One np.rot90 turn: pixel (x, y) goes to (y, side - 1 - x) and a direction (dx, dy) to
    (dy, -dx), which is theta - 90 in Jacquard's convention (GR-ConvNet's angle + 90)."""
    return replace(g, x=g.y, y=side - 1 - g.x, theta_deg=g.theta_deg - 90.0)


def zoom_crop(side: int, zoom: float) -> tuple[int, int]:
    """(first index, crop side) of the central crop, the public code's integer rounding."""
    sr = int(side * (1.0 - zoom)) // 2
    return sr, side - 2 * sr


def zoom_grasp(g: Grasp, side: int, zoom: float) -> Grasp:
    """Maps a grasp through the crop-and-resize with the pixel-centre convention PIL resamples
    with, so rectangles stay exactly on the pixels they covered."""
    sr, m = zoom_crop(side, zoom)
    s = side / m
    return Grasp(
        x=(g.x + 0.5 - sr) * s - 0.5,
        y=(g.y + 0.5 - sr) * s - 0.5,
        theta_deg=g.theta_deg,
        opening=g.opening * s,
        jaw=g.jaw * s,
    )


def apply_augment(img: RawImage, aug: Augment) -> RawImage:
    side = img.rgb.shape[0]
    rgb, depth, grasps, ignore = img.rgb, img.depth, list(img.grasps), img.ignore
    k = aug.quarter_turns % 4
    if k:
        rgb = np.ascontiguousarray(np.rot90(rgb, k, axes=(0, 1)))
        depth = np.ascontiguousarray(np.rot90(depth, k, axes=(0, 1)))
        if ignore is not None:
            ignore = np.ascontiguousarray(np.rot90(ignore, k, axes=(0, 1)))
        for _ in range(k):
            grasps = [rotate_grasp_quarter(g, side) for g in grasps]
    sr, m = zoom_crop(side, aug.zoom)
    if sr > 0:
        rgb = resize_rgb(np.ascontiguousarray(rgb[sr : sr + m, sr : sr + m]), side)
        depth = resize_depth(depth[sr : sr + m, sr : sr + m], side)
        if ignore is not None:
            ignore = resize_mask(np.ascontiguousarray(ignore[sr : sr + m, sr : sr + m]), side)
        grasps = [zoom_grasp(g, side, aug.zoom) for g in grasps]
    return RawImage(id=img.id, rgb=rgb, depth=depth, grasps=grasps, ignore=ignore)


# ---- network input and targets ----------------------------------------------------------------


def fill_depth(depth: np.ndarray) -> np.ndarray:
    """Pixels without depth (0, negative or non-finite) take the farthest valid depth, the
    table, as the harness does in place of the reference's inpainting."""
    valid = np.isfinite(depth) & (depth > 0)
    far = float(depth[valid].max()) if valid.any() else 0.0
    return np.where(valid, depth, np.float32(far)).astype(np.float32)


def input_tensor(rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The harness's `input_tensor`: 4 x H x W float32, channels [depth, R, G, B]. Means are
    taken in float64 like the Rust code, so both agree to float32 rounding."""
    d = fill_depth(depth).astype(np.float64)
    d = np.clip(d - d.mean(), -1.0, 1.0)
    c = rgb.astype(np.float64) / 255.0
    c = c - c.mean()
    out = np.empty((4,) + depth.shape, dtype=np.float32)
    out[0] = d
    out[1:] = np.moveaxis(c, -1, 0)
    return out


def draw_targets(grasps: Sequence[Grasp], side: int) -> np.ndarray:
    """GR-ConvNet's targets, 4 x side x side: pos = 1 inside each rectangle's compact polygon
    (opening / 3 along the axis, full jaw across), cos 2a, sin 2a with GR-ConvNet's angle a,
    and width clip(opening, 0, 150) / 150. Later rectangles overwrite earlier ones, as there."""
    pos = np.zeros((side, side), np.float32)
    ang = np.zeros((side, side), np.float32)
    width = np.zeros((side, side), np.float32)
    for g in grasps:
        pts = g.corners(along=g.opening / 3.0)
        rr, cc = polygon(pts[:, 0], pts[:, 1], (side, side))
        pos[rr, cc] = 1.0
        ang[rr, cc] = g.gr_angle
        width[rr, cc] = g.opening
    # Outside the polygons the angle is 0, so cos 2a = 1 there, as in the public targets.
    return np.stack([pos, np.cos(2 * ang), np.sin(2 * ang), np.clip(width, 0.0, WIDTH_SCALE) / WIDTH_SCALE]).astype(
        np.float32
    )


@dataclass
class Sample:
    """One network sample: `x` 4 x 224 x 224, `y` the four targets and the loss weight (0 on
    ignored pixels, 1 elsewhere), `grasps` the ground truth in the same (possibly augmented)
    pixels, for the metric."""

    id: str
    x: np.ndarray
    y: np.ndarray
    grasps: list[Grasp]


class GraspDataset:
    """The images of one split; `sample(i, aug)` builds sample i (no augmentation for None)."""

    def __init__(
        self,
        root: Path,
        rows: Sequence[ManifestRow],
        depth: DepthSource = "stereo",
        background: Background = "keep",
    ) -> None:
        self.root = Path(root)
        self.rows = list(rows)
        self.depth: DepthSource = depth
        self.background: Background = background
        check_files(self.root, self.rows, depth)

    def __len__(self) -> int:
        return len(self.rows)

    def raw(self, i: int) -> RawImage:
        return load_raw(self.root, self.rows[i], self.depth, self.background)

    def mask(self, i: int) -> np.ndarray:
        """Image i's labelled objects (`_mask.png`) at the network's side, as a bool array."""
        row = self.rows[i]
        mask = _read(Path(f"{row.base(self.root)}_mask.png"), "the labelled objects' mask", _png("L")) > 127
        return resize_mask(mask, SIZE)

    def sample(self, i: int, aug: Augment | None = None) -> Sample:
        return self.sample_of(self.raw(i), aug)

    def sample_of(self, img: RawImage, aug: Augment | None = None) -> Sample:
        """The sample of an image already read (validation reads it once for the net and MGA)."""
        if aug is not None:
            img = apply_augment(img, aug)
        side = img.rgb.shape[0]
        weight = np.ones((1, side, side), np.float32)
        if img.ignore is not None:
            weight[0, img.ignore] = 0.0
        y = np.concatenate([draw_targets(img.grasps, side), weight])
        return Sample(id=img.id, x=input_tensor(img.rgb, img.depth), y=y, grasps=img.grasps)
