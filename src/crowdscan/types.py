"""The nouns of crowdscan: plain, frozen, validated at construction; no algorithms.

Units are SI (metres, radians, seconds); stamps are integer nanoseconds of the
recording's clock.  Arrays are plain ``numpy`` arrays, never subclasses, and are
made read-only on construction so that no stage can modify another stage's input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import Any, Literal, TypeVar

import numpy as np
from numpy.typing import NDArray

from crowdscan.errors import InputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

NS_PER_S = 1_000_000_000

_ArrayT = TypeVar("_ArrayT", bound=NDArray[Any])


def _frozen_array(
    value: object, dtype: type, name: str, shape: tuple[int | None, ...]
) -> NDArray[Any]:
    """Return ``value`` as a read-only array of ``dtype`` and check its shape.

    ``None`` in ``shape`` accepts any length along that axis.
    """
    array: NDArray[Any] = np.array(value, dtype=dtype, copy=True)
    got = array.shape
    if len(got) != len(shape):
        raise InputError(f"{name}: expected shape {shape}, got {got}")
    # a plain loop: this runs for every array of every noun, any(generator) cost more
    for n, want in zip(got, shape, strict=True):
        if want is not None and n != want:
            raise InputError(f"{name}: expected shape {shape}, got {got}")
    array.setflags(write=False)
    return array


@lru_cache(maxsize=64)
def _isotropic(sigma: float) -> FloatArray:
    """The read-only 2 × 2 ``sigma² I``, cached: detectors build it every frame with one sigma."""
    block: FloatArray = np.eye(2) * sigma**2
    block.setflags(write=False)
    return block


def isotropic_covariances(m: int, sigma: float) -> FloatArray:
    """``(m, 2, 2)`` read-only covariances ``sigma² I`` (contiguous)."""
    cov = np.empty((m, 2, 2))
    cov[...] = _isotropic(sigma)
    cov.setflags(write=False)
    return cov


def _given_or_ones(value: object | None, dtype: type, name: str, n: int) -> NDArray[Any]:
    """``value`` as by :func:`_frozen_array` with shape ``(n,)``, or fresh read-only ones."""
    if value is not None:
        return _frozen_array(value, dtype, name, (n,))
    ones: NDArray[Any] = np.empty(n, dtype)
    ones.fill(1)   # np.ones is a Python-level empty + copyto: twice the cost on short arrays
    ones.setflags(write=False)
    return ones


def read_only(array: _ArrayT) -> _ArrayT:
    """``array``, made read-only in place (for arrays a noun's maker just built)."""
    array.setflags(write=False)
    return array


def _set(obj: object, name: str, value: object) -> None:
    # frozen dataclasses need object.__setattr__ to normalise fields in __post_init__
    object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class ScannerPose:
    """Pose of a scanner in the world frame: ``world = R(yaw) @ local + (x, y)``."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise InputError(f"scanner pose: {name} is {value}, must be finite")
            _set(self, name, value)

    def matrix(self) -> FloatArray:
        """The 3 × 3 homogeneous transform scanner → world."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class Scanner:
    """One 2-D laser scanner: its beam geometry (from the first LaserScan) and pose.

    Parameters
    ----------
    name : str
        The LaserScan topic (unique key of the scanner in a recording).
    frame_id : str
        The ``header.frame_id`` of its messages.
    angle_min, angle_increment : float
        Beam ``i`` points at ``angle_min + i * angle_increment`` (radians, CCW,
        0 along the scanner's +x).  ``angle_increment`` may be negative.
    n_beams : int
        Number of beams (``len(ranges)`` of the messages).
    range_min, range_max : float
        Valid range interval (REP 117).
    pose : ScannerPose
        Scanner → world.
    scan_time : float
        Nominal period between scans in seconds (0 when unknown).
    time_increment : float
        Time between beams in seconds, as in the message (kept for exact round trips).
    pose_source : str
        Where the pose came from: ``"toml"``, ``"tf_static"``, ``"identity"``,
        ``"registration"`` or ``"simulation"``.
    """

    name: str
    frame_id: str
    angle_min: float
    angle_increment: float
    n_beams: int
    range_min: float
    range_max: float
    pose: ScannerPose = field(default_factory=ScannerPose)
    scan_time: float = 0.0
    time_increment: float = 0.0
    pose_source: str = "identity"

    def __post_init__(self) -> None:
        ctx = f"scanner {self.name}"
        for name in ("angle_min", "angle_increment", "range_min", "range_max",
                     "scan_time", "time_increment"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise InputError(f"{ctx}: {name} is {value}, must be finite")
            _set(self, name, value)
        if self.angle_increment == 0.0:
            raise InputError(f"{ctx}: angle_increment is 0")
        if int(self.n_beams) < 1:
            raise InputError(f"{ctx}: n_beams is {self.n_beams}, must be >= 1")
        _set(self, "n_beams", int(self.n_beams))
        if not 0.0 <= self.range_min < self.range_max:
            raise InputError(
                f"{ctx}: range limits [{self.range_min}, {self.range_max}] are not 0 <= min < max"
            )

    @cached_property
    def angles(self) -> FloatArray:
        """(n_beams,) beam angles in the scanner frame, in message order."""
        angles = self.angle_min + self.angle_increment * np.arange(self.n_beams, dtype=np.float64)
        angles.setflags(write=False)
        return angles

    @cached_property
    def directions(self) -> FloatArray:
        """(n_beams, 2) unit vectors ``(cos, sin)`` of :attr:`angles`, read-only.

        Computed once per scanner: the world points of every scan need them,
        and ``np.cos(angles)[beams]`` is bit-identical to ``np.cos(angles[beams])``.
        """
        a = self.angles
        directions = np.stack((np.cos(a), np.sin(a)), axis=-1)
        directions.setflags(write=False)
        return directions

    @property
    def resolution(self) -> float:
        """Absolute angular step between beams, radians."""
        return abs(self.angle_increment)

    @property
    def fov(self) -> float:
        """Field of view spanned by the beams, radians."""
        return self.resolution * (self.n_beams - 1)

    @property
    def angle_max(self) -> float:
        """Angle of the last beam."""
        return self.angle_min + self.angle_increment * (self.n_beams - 1)

    def with_pose(self, pose: ScannerPose, source: str) -> Scanner:
        """A copy of this scanner at another pose."""
        return Scanner(self.name, self.frame_id, self.angle_min, self.angle_increment,
                       self.n_beams, self.range_min, self.range_max, pose, self.scan_time,
                       self.time_increment, source)


@dataclass(frozen=True, eq=False)
class Scan:
    """One sweep of one scanner.

    ``ranges`` follow REP 117 after normalisation by the reader: a finite value
    is a valid return inside ``[range_min, range_max)``; ``+inf`` is "no return"
    (free space up to ``range_max``); ``NaN`` is invalid (error, too close,
    below ``range_min``), i.e. nothing is known along that beam.

    Parameters
    ----------
    scanner : Scanner
    stamp_ns : int
        ``header.stamp`` in nanoseconds.
    ranges : (n_beams,) ndarray of float64
    index : int
        Position of this scan within its topic (0-based), for error messages.
    """

    scanner: Scanner
    stamp_ns: int
    ranges: FloatArray
    index: int = 0

    def __post_init__(self) -> None:
        ranges = _frozen_array(self.ranges, np.float64, f"scan {self.index} of {self.scanner.name}",
                               (self.scanner.n_beams,))
        _set(self, "ranges", ranges)
        _set(self, "stamp_ns", int(self.stamp_ns))

    @property
    def time(self) -> float:
        """Stamp in seconds."""
        return self.stamp_ns / NS_PER_S

    @property
    def valid(self) -> BoolArray:
        """(n_beams,) True where the beam returned a finite range."""
        return np.isfinite(self.ranges)


@dataclass(frozen=True, eq=False)
class Frame:
    """The latest scan of each scanner within one frame period.

    ``scans`` holds at most one scan per scanner, in the order of the
    recording's scanners; a scanner without a scan in the period is absent.
    ``stamp_ns`` is the frame's own time (the newest scan's stamp); each scan
    keeps its own stamp.
    """

    stamp_ns: int
    scans: tuple[Scan, ...]
    index: int = 0

    @property
    def time(self) -> float:
        """Stamp in seconds."""
        return self.stamp_ns / NS_PER_S


@dataclass(frozen=True, eq=False)
class Points:
    """World-frame returns and who saw them.

    Parameters
    ----------
    xy : (N, 2) ndarray of float64
    scanner_index : (N,) ndarray of int64
        Index of the scanner in the recording's scanner list.
    beam : (N,) ndarray of int64
        Beam index within that scanner.
    """

    xy: FloatArray
    scanner_index: IntArray
    beam: IntArray

    def __post_init__(self) -> None:
        xy = _frozen_array(self.xy, np.float64, "points.xy", (None, 2))
        n = xy.shape[0]
        _set(self, "xy", xy)
        _set(self, "scanner_index", _frozen_array(self.scanner_index, np.int64,
                                                  "points.scanner_index", (n,)))
        _set(self, "beam", _frozen_array(self.beam, np.int64, "points.beam", (n,)))
        if not np.isfinite(xy).all():
            raise InputError("points.xy: contains non-finite coordinates")

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    @classmethod
    def adopt(cls, xy: FloatArray, scanner_index: IntArray, beam: IntArray) -> Points:
        """Points from fresh arrays nobody else holds, already of the right dtypes and shapes.

        No copies and no checks (the caller guarantees them): for the per-frame
        path of :func:`~crowdscan.worldpoints.world_points`, where the three
        copies of the validating constructor were a measurable part of the
        frame.  The arrays are made read-only.
        """
        for array in (xy, scanner_index, beam):
            array.setflags(write=False)
        points = object.__new__(cls)
        points.__dict__.update(xy=xy, scanner_index=scanner_index, beam=beam)
        return points

    @staticmethod
    def empty() -> Points:
        """No points."""
        return Points(np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64))


@dataclass(frozen=True, eq=False)
class Segment:
    """One node of [R]'s split tree (or one threshold segment).

    Parameters
    ----------
    scanner : int
        Index of the scanner whose returns these are.
    beams : (k,) ndarray of int64
        Beam indices of the returns, in angular order.
    xy : (k, 2) ndarray of float64
        The returns in the world frame.
    strength : float
        Path strength ``s(p)`` ([R] §5.2); 1 for threshold segments.
    probability : float
        ``P(p_i)`` ([R] eq. 20): probability that this segment is one pedestrian.
    parent : int
        Index of the parent node in the scan's segment list, ``-1`` for the root.
    width : float
        ``w(p)`` in metres ([R] §5.4).
    """

    scanner: int
    beams: IntArray
    xy: FloatArray
    strength: float
    probability: float
    parent: int = -1
    width: float = 0.0

    def __post_init__(self) -> None:
        beams = _frozen_array(self.beams, np.int64, "segment.beams", (None,))
        _set(self, "beams", beams)
        _set(self, "xy", _frozen_array(self.xy, np.float64, "segment.xy", (beams.shape[0], 2)))
        for name in ("strength", "probability"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= 1.0 + 1e-9:
                raise InputError(f"segment.{name} is {value}, must be in [0, 1]")
            _set(self, name, value)


@dataclass(frozen=True, eq=False)
class ExtendedObject:
    """A fused elliptical object ([R] §6).

    Parameters
    ----------
    center : (2,) ndarray
        World-frame centre.
    axes : (2,) ndarray
        Semi-axis lengths (length ≥ width), metres.
    angle : float
        Orientation of the long axis, radians.
    probability : float
        ``P(a, b)`` ([R] eq. 23).
    segments : tuple of (scanner, segment index) pairs
        The segments it was built from.
    """

    center: FloatArray
    axes: FloatArray
    angle: float
    probability: float
    segments: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        _set(self, "center", _frozen_array(self.center, np.float64, "object.center", (2,)))
        _set(self, "axes", _frozen_array(self.axes, np.float64, "object.axes", (2,)))
        _set(self, "angle", float(self.angle))
        _set(self, "probability", float(self.probability))


DetectionKind = Literal["foot", "body", "cluster", "object"]


@dataclass(frozen=True, eq=False)
class Detections:
    """All measurements of one frame, stacked (the tracker consumes them at once).

    Parameters
    ----------
    stamp_ns : int
        The frame's time.
    xy : (M, 2) ndarray
        Measured positions, world frame.
    cov : (M, 2, 2) ndarray
        Measurement covariances.
    existence : (M,) ndarray
        Probability that each measurement is a real person/foot (1 when unknown).
    new : (M,) ndarray of bool
        True for measurements the tracker should use to update/birth ([C]'s
        newly appeared maxima); False for persisting ones (keep-alive only).
    intensity : (M,) ndarray
        Detector strength (normalised density for feet; 1 otherwise).
    kind : str
        What a measurement is: ``"foot"``, ``"body"``, ``"cluster"``, ``"object"``.
    """

    stamp_ns: int
    xy: FloatArray
    cov: FloatArray
    existence: FloatArray
    new: BoolArray
    intensity: FloatArray
    kind: DetectionKind = "foot"

    def __post_init__(self) -> None:
        xy = _frozen_array(self.xy, np.float64, "detections.xy", (None, 2))
        m = xy.shape[0]
        if not np.isfinite(xy).all():
            raise InputError(f"detections at t={self.stamp_ns / NS_PER_S:.6f}: non-finite xy")
        _set(self, "stamp_ns", int(self.stamp_ns))
        _set(self, "xy", xy)
        _set(self, "cov", _frozen_array(self.cov, np.float64, "detections.cov", (m, 2, 2)))
        _set(self, "existence", _frozen_array(self.existence, np.float64,
                                              "detections.existence", (m,)))
        _set(self, "new", _frozen_array(self.new, np.bool_, "detections.new", (m,)))
        _set(self, "intensity", _frozen_array(self.intensity, np.float64,
                                              "detections.intensity", (m,)))

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    @staticmethod
    def build(stamp_ns: int, xy: FloatArray, sigma: float, *, existence: FloatArray | None = None,
              new: BoolArray | None = None, intensity: FloatArray | None = None,
              kind: DetectionKind = "foot") -> Detections:
        """Detections with isotropic covariance ``sigma² I`` and defaults for the rest.

        The same checks and copies of the caller's arrays as the constructor,
        but the arrays made here (covariances, defaults) are not copied again:
        detectors call this every frame.
        """
        xy = _frozen_array(np.asarray(xy, dtype=np.float64).reshape(-1, 2), np.float64,
                           "detections.xy", (None, 2))
        m = xy.shape[0]
        if not np.isfinite(xy).all():
            raise InputError(f"detections at t={stamp_ns / NS_PER_S:.6f}: non-finite xy")
        fields = {"stamp_ns": int(stamp_ns), "xy": xy, "cov": isotropic_covariances(m, sigma),
                  "existence": _given_or_ones(existence, np.float64, "detections.existence", m),
                  "new": _given_or_ones(new, np.bool_, "detections.new", m),
                  "intensity": _given_or_ones(intensity, np.float64, "detections.intensity", m),
                  "kind": kind}
        detections = object.__new__(Detections)
        detections.__dict__.update(fields)
        return detections

    @classmethod
    def adopt(cls, stamp_ns: int, xy: FloatArray, sigma: float, new: BoolArray,
              intensity: FloatArray, kind: DetectionKind) -> Detections:
        """:meth:`build` from fresh arrays nobody else holds, of the right dtypes and shapes.

        No copies and no checks (the caller guarantees finite ``xy`` of shape
        ``(M, 2)`` and ``(M,)`` ``new`` and ``intensity``): for a detector's
        per-frame path (:meth:`~crowdscan.legs.Accumulator.step`), where
        :meth:`build`'s copies and checks were a measurable part of the stage.
        The arrays are made read-only.
        """
        m = xy.shape[0]
        for array in (xy, new, intensity):
            array.setflags(write=False)
        detections = object.__new__(cls)
        detections.__dict__.update(stamp_ns=int(stamp_ns), xy=xy,
                                   cov=isotropic_covariances(m, sigma),
                                   existence=_given_or_ones(None, np.float64, "", m),
                                   new=new, intensity=intensity, kind=kind)
        return detections

    @staticmethod
    def empty(stamp_ns: int, kind: DetectionKind = "foot") -> Detections:
        """No measurements."""
        return Detections.build(stamp_ns, np.zeros((0, 2)), 1.0, kind=kind)


TrackStatus = Literal["tentative", "confirmed", "deleted"]


@dataclass(eq=False)
class Track:
    """One tracked person — the one mutable noun, owned by the tracker.

    ``state`` is ``[x, y, vx, vy]`` of the person (not of a foot), ``cov`` its
    4 × 4 covariance.
    """

    id: int
    state: FloatArray
    cov: FloatArray
    existence: float
    status: TrackStatus = "tentative"
    born_ns: int = 0
    last_update_ns: int = 0
    hits: int = 0


@dataclass(frozen=True, eq=False)
class TrackEstimate:
    """A confirmed track's output in one frame (what ``tracks.csv`` holds)."""

    id: int
    state: FloatArray
    cov: FloatArray
    existence: float

    def __post_init__(self) -> None:
        _set(self, "state", _frozen_array(self.state, np.float64, "track.state", (4,)))
        _set(self, "cov", _frozen_array(self.cov, np.float64, "track.cov", (4, 4)))


@dataclass(frozen=True, eq=False)
class StepResult:
    """Everything one pipeline step made (for results, viz, evaluation, debugging)."""

    frame: Frame
    points: Points
    detections: Detections
    tracks: tuple[TrackEstimate, ...]
    count: float | None = None
    timings: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """True positions of the people present at one time."""

    stamp_ns: int
    ids: IntArray
    xy: FloatArray

    def __post_init__(self) -> None:
        xy = _frozen_array(self.xy, np.float64, "ground_truth.xy", (None, 2))
        _set(self, "xy", xy)
        _set(self, "ids", _frozen_array(self.ids, np.int64, "ground_truth.ids", (xy.shape[0],)))
