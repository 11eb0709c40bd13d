"""The whole configuration: every stage's frozen ``…Params`` composed into one TOML file.

Layout (every table optional; a missing key takes the stage's documented
default; an unknown table or key is a :class:`~crowdscan.errors.ConfigError`
naming it)::

    [pipeline]                 PipelineParams: mode, which method each stage uses, coverage
    [background.reference]     crowdscan.background.ReferenceParams
    [background.occupancy]     crowdscan.background.OccupancyParams
    [background.world]         crowdscan.background.worldgrid.WorldGridParams
    [legs.accumulation]        crowdscan.legs.AccumulationParams
    [legs.clustering]          crowdscan.legs.ClusteringParams
    [legs.segments]            crowdscan.legs.segments.SegmentsParams
    [segmentation.fuzzy]       crowdscan.segmentation.fuzzy.FuzzyParams
    [segmentation.threshold]   crowdscan.segmentation.threshold.ThresholdParams
    [fusion]                   crowdscan.fusion.FusionParams
    [tracker]                  crowdscan.tracking.tracker.TrackerParams
    [tracking.rbmcdaf]         crowdscan.tracking.rbmcdaf.RBMCDAFParams
    [tracking.graph]           crowdscan.tracking.graph.GraphParams
    [tracking.offline]         crowdscan.tracking.offline.OfflineParams
    [registration]             crowdscan.registration.RegistrationParams
    [evaluation]               crowdscan.evaluation.tracking.EvaluationParams

One configuration serves every command: ``track``, ``count``, ``detect``,
``foreground``, ``register`` and ``evaluate`` each read the tables of the
stages they run (a ``crowdscan track`` configuration works for ``count``),
and the choices their options make (``count --method``, ``detect
--detector``, ``--background``) are ``[pipeline]`` keys.
:func:`Config.to_dict` gives the *effective* configuration (every value,
defaults included), which every command writes as ``config.toml`` beside its
results; loading that file back gives the same :class:`Config`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from typing import Any, Literal

from crowdscan.background import OccupancyParams, ReferenceParams
from crowdscan.background.worldgrid import WorldGridParams
from crowdscan.errors import ConfigError
from crowdscan.evaluation.tracking import EvaluationParams
from crowdscan.fusion import FusionParams
from crowdscan.legs import AccumulationParams, ClusteringParams
from crowdscan.legs.segments import SegmentsParams
from crowdscan.params import check, params_from_dict, params_to_dict
from crowdscan.registration import RegistrationParams
from crowdscan.segmentation.fuzzy import FuzzyParams
from crowdscan.segmentation.threshold import ThresholdParams
from crowdscan.tomlio import load_toml
from crowdscan.tracking.graph import GraphParams
from crowdscan.tracking.offline import OfflineParams
from crowdscan.tracking.rbmcdaf import RBMCDAFParams
from crowdscan.tracking.tracker import TrackerParams

Mode = Literal["legs", "bodies"]


@dataclass(frozen=True)
class PipelineParams:
    """How the stages are wired.

    Parameters
    ----------
    mode : {"legs", "bodies"}
        ``legs``: scanners at ankle height, [C]'s accumulated-distribution
        stance-foot detector; ``bodies``: waist height, [R]'s fuzzy segments
        fused over scanners (default ``legs``).
    background : {"reference", "occupancy", "none", "world"}
        Static/dynamic separation (default ``reference``, [C] §3); ``crowdscan
        count``, ``detect`` and ``foreground`` take it too (``--background``,
        ``foreground --method``); ``none``: every valid return is foreground
        (a moving platform, see ``platform``); ``world``: [R]'s occupancy on a
        local grid in the fixed frame (a moving platform placed by ``/tf``,
        :mod:`crowdscan.background.worldgrid`, ``[background.world]``).
    detector : {"accumulation", "clustering", "segments"}
        Legs mode: [C]'s accumulated distribution (§4.2, default), the
        single-frame clustering baseline (§4.1; no region coherency then) or
        leg-sized segments of the raw scan paired into people
        (:mod:`crowdscan.legs.segments`, ``[legs.segments]``; needs no
        background); ``crowdscan detect --detector``.
    platform : {"auto", "fixed", "moving"}
        ``fixed``: the configured background and detector; ``moving``: the
        scanner moves and no odometry places it, so ``background = "none"`` and
        ``detector = "segments"`` whatever they say; ``auto`` (default): the
        recording decides (:func:`crowdscan.io.motion.platform_of`: a moving
        ``/tf`` chain, or no poses at all and scans that do not stay alike, is
        ``moving``).
    segmentation : {"fuzzy", "threshold"}
        Bodies mode: [R]'s fuzzy split tree (§5, default) or the threshold
        baseline (§4, ``[segmentation.threshold]``); ``crowdscan count --method``.
    association : {"independent", "rbmcdaf"}
        Independent MAP association ([C] §6.2) or RBMC-DAF for close groups
        (§6.3) (default ``rbmcdaf``).
    coverage_range : float
        Range cap (m) of the covered area used for the clutter density
        (default 15).
    body_detections : {"objects", "segments"}
        Bodies mode: fused extended objects ([R] §6) or, e.g. for one scanner,
        the single-scanner segments (default ``objects``; with one scanner
        ``objects`` are single-view objects).
    min_existence : float
        Bodies mode: objects/segments less probable than this are not given to
        the tracker (default 0.05).
    seed : int
        Seed of the random generator of stochastic stages (RBMC-DAF), >= 0.
    first_pass : bool
        On a recording file (``track``, ``count``, ``detect``,
        ``foreground``) without ``--learn``: learn the background from the
        whole recording before processing it, so there is output from the
        first frame (default true); false: process the file as a live stream,
        the background learned as it goes (``--no-first-pass``).
    range_margin : float
        Foreground returns farther than ``range_max − range_margin`` of their
        scanner are not given to the detectors of the tracking pipeline,
        metres (default 0.3; 0 = none dropped): near its range limit a
        scanner returns a surface only now and then, so the background cannot
        learn it and it flickers as foreground (0.3: on the real demo bag a
        wall at 5.3 m of a 5.6 m scanner otherwise held a false track most of
        the time).  On a moving platform (``platform = "moving"``) none are
        dropped: there is no per-beam background to flicker, and the returns
        near the limit are the far people (the simulated robot's scanner
        reaches 5.6 m; dropping beyond 5.3 m missed most people there).
        ``crowdscan count``, ``detect`` and ``foreground`` write the
        background model's foreground as it is and do not apply it.
    tentative_history : bool
        With the offline stage (``[tracking.offline] enabled``): a track's rows
        from its birth to its confirmation — one or two steps, ≈ 0.5–1 s, that
        the causal tracker does not report — go to the offline stage too once
        it is confirmed, so a trajectory starts where the person was first
        detected (default true; on the family's tuning seeds these first
        moments were most of the misses).  The causal rows are unchanged.
    """

    mode: Mode = "legs"
    background: Literal["reference", "occupancy", "none", "world"] = "reference"
    detector: Literal["accumulation", "clustering", "segments"] = "accumulation"
    segmentation: Literal["fuzzy", "threshold"] = "fuzzy"
    association: Literal["independent", "rbmcdaf"] = "rbmcdaf"
    coverage_range: float = 15.0
    body_detections: Literal["objects", "segments"] = "objects"
    min_existence: float = 0.05
    seed: int = 0
    first_pass: bool = True
    range_margin: float = 0.3
    platform: Literal["auto", "fixed", "moving"] = "auto"
    tentative_history: bool = True

    def __post_init__(self) -> None:
        check(self.mode in ("legs", "bodies"), f"mode = {self.mode!r}: expected legs or bodies")
        check(self.background in ("reference", "occupancy", "none", "world"),
              f"background = {self.background!r}: expected reference, occupancy, none "
              "or world")
        check(self.detector in ("accumulation", "clustering", "segments"),
              f"detector = {self.detector!r}: expected accumulation, clustering or segments")
        check(self.platform in ("auto", "fixed", "moving"),
              f"platform = {self.platform!r}: expected auto, fixed or moving")
        check(self.segmentation in ("fuzzy", "threshold"),
              f"segmentation = {self.segmentation!r}: expected fuzzy or threshold")
        check(self.association in ("independent", "rbmcdaf"),
              f"association = {self.association!r}: expected independent or rbmcdaf")
        check(self.body_detections in ("objects", "segments"),
              f"body_detections = {self.body_detections!r}: expected objects or segments")
        check(math.isfinite(self.coverage_range) and self.coverage_range > 0,
              f"coverage_range = {self.coverage_range} must be > 0")
        check(0.0 <= self.min_existence <= 1.0,
              f"min_existence = {self.min_existence} must be in [0, 1]")
        check(math.isfinite(self.range_margin) and self.range_margin >= 0,
              f"range_margin = {self.range_margin} must be >= 0")
        check(self.seed >= 0, f"seed = {self.seed} must be >= 0")


# (TOML path, Config attribute, params class)
SECTIONS: tuple[tuple[tuple[str, ...], str, type], ...] = (
    (("pipeline",), "pipeline", PipelineParams),
    (("background", "reference"), "reference", ReferenceParams),
    (("background", "occupancy"), "occupancy", OccupancyParams),
    (("background", "world"), "world", WorldGridParams),
    (("legs", "accumulation"), "accumulation", AccumulationParams),
    (("legs", "clustering"), "clustering", ClusteringParams),
    (("legs", "segments"), "segments", SegmentsParams),
    (("segmentation", "fuzzy"), "fuzzy", FuzzyParams),
    (("segmentation", "threshold"), "threshold", ThresholdParams),
    (("fusion",), "fusion", FusionParams),
    (("tracker",), "tracker", TrackerParams),
    (("tracking", "rbmcdaf"), "rbmcdaf", RBMCDAFParams),
    (("tracking", "graph"), "graph", GraphParams),
    (("tracking", "offline"), "offline", OfflineParams),
    (("registration",), "registration", RegistrationParams),
    (("evaluation",), "evaluation", EvaluationParams),
)


@dataclass(frozen=True)
class Config:
    """Every stage's parameters (see the module docstring for the TOML layout)."""

    pipeline: PipelineParams = field(default_factory=PipelineParams)
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    occupancy: OccupancyParams = field(default_factory=OccupancyParams)
    world: WorldGridParams = field(default_factory=WorldGridParams)
    accumulation: AccumulationParams = field(default_factory=AccumulationParams)
    clustering: ClusteringParams = field(default_factory=ClusteringParams)
    segments: SegmentsParams = field(default_factory=SegmentsParams)
    fuzzy: FuzzyParams = field(default_factory=FuzzyParams)
    threshold: ThresholdParams = field(default_factory=ThresholdParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)
    rbmcdaf: RBMCDAFParams = field(default_factory=RBMCDAFParams)
    graph: GraphParams = field(default_factory=GraphParams)
    offline: OfflineParams = field(default_factory=OfflineParams)
    registration: RegistrationParams = field(default_factory=RegistrationParams)
    evaluation: EvaluationParams = field(default_factory=EvaluationParams)

    @staticmethod
    def from_dict(table: Mapping[str, Any], source: str = "") -> Config:
        """Build from a parsed TOML document.

        Raises
        ------
        ConfigError
            Unknown table or key, wrong type, invalid value — naming the
            ``[table] key`` (and ``source``, e.g. the file).
        """
        prefix = f"{source}: " if source else ""
        known_paths = {path for path, _, _ in SECTIONS}
        parents = {path[:k] for path in known_paths for k in range(1, len(path))}

        def walk(node: Mapping[str, Any], path: tuple[str, ...]) -> None:
            for key, value in node.items():
                sub = (*path, key)
                if sub in known_paths:
                    if not isinstance(value, Mapping):
                        raise ConfigError(f"{prefix}[{'.'.join(sub)}] must be a table")
                    continue
                if sub in parents and isinstance(value, Mapping):
                    walk(value, sub)
                    continue
                where = f"[{'.'.join(path)}] key" if path else "table"
                known = sorted({p[len(path)] for p in known_paths if p[:len(path)] == path
                                and len(p) > len(path)})
                raise ConfigError(f"{prefix}unknown {where} {key!r} (known: {', '.join(known)})")

        walk(table, ())
        kwargs: dict[str, Any] = {}
        for path, attr, cls in SECTIONS:
            node: Any = table
            for part in path:
                node = node.get(part, {}) if isinstance(node, Mapping) else {}
            try:
                kwargs[attr] = params_from_dict(cls, node, ".".join(path))
            except ConfigError as err:
                raise ConfigError(f"{prefix}{err}") from err
        return Config(**kwargs)

    @staticmethod
    def load(path: str | PathLike[str]) -> Config:
        """Read a TOML file (missing → InputError, bad TOML/keys/values → ConfigError)."""
        return Config.from_dict(load_toml(path), str(path))

    def to_dict(self) -> dict[str, Any]:
        """The effective configuration as nested TOML tables."""
        out: dict[str, Any] = {}
        for path, attr, _ in SECTIONS:
            node = out
            for part in path[:-1]:
                node = node.setdefault(part, {})
            node[path[-1]] = params_to_dict(getattr(self, attr))
        return out

    def replace(self, **changes: Any) -> Config:
        """A copy with some sections replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def with_section(self, attr: str, **changes: Any) -> Config:
        """A copy with some values of one section changed (validated).

        ``attr`` is the :class:`Config` attribute, e.g.
        ``cfg.with_section("threshold", d_max=0.35)``; an unknown section or
        key, or a value the section refuses, is a :class:`ConfigError` naming
        the table.
        """
        path = next((p for p, a, _ in SECTIONS if a == attr), None)
        if path is None:
            raise ConfigError(f"unknown configuration section {attr!r}")
        table = ".".join(path)
        try:
            return self.replace(**{attr: dataclasses.replace(getattr(self, attr), **changes)})
        except TypeError as err:
            raise ConfigError(f"[{table}] {err}") from err
        except ConfigError as err:
            raise ConfigError(f"[{table}] {err}") from err

    def with_pipeline(self, **changes: Any) -> Config:
        """A copy with some ``[pipeline]`` values changed (validated)."""
        return self.with_section("pipeline", **changes)
