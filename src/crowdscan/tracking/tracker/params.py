"""The tracker's parameters: one table per component (``[tracker.motion]`` …)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from crowdscan.params import check
from crowdscan.tracking.tracker.body import BodyParams
from crowdscan.tracking.tracker.confirmation import ConfirmationParams
from crowdscan.tracking.tracker.deletion import DeletionParams
from crowdscan.tracking.tracker.detection import DetectionParams
from crowdscan.tracking.tracker.initiation import InitiationParams
from crowdscan.tracking.tracker.keepalive import KeepaliveParams
from crowdscan.tracking.tracker.merging import MergingParams
from crowdscan.tracking.tracker.motion import MotionParams
from crowdscan.tracking.tracker.problem import AssociationParams


@dataclass(frozen=True)
class TrackerParams:
    """Parameters of the filters and of track management (SPEC.md §5.1–5.3, §5.6).

    Parameters
    ----------
    motion : MotionParams
        Constant-velocity model and the clock (``q``, ``backward_tolerance``).
    detection : DetectionParams
        Per-target ``P_D`` and the foot model (``step_rate``, ``sigma_along`` …).
    association : AssociationParams
        Gates, clutter and the coherency cue (``gate_d2``, ``clutter`` …).
    initiation : InitiationParams
        Births (``birth_exclusion``, ``birth_score`` …).
    confirmation : ConfirmationParams
        The sequential test's score and the confirmation rules.
    keepalive : KeepaliveParams
        Support of standing people by persisting maxima.
    body : BodyParams
        Body-centre measurements from the frame's points (legs mode).
    deletion : DeletionParams
        Expiry, tentative deletion and the reporting window.
    merging : MergingParams
        Duplicate tracks of one person.
    """

    motion: MotionParams = field(default_factory=MotionParams)
    detection: DetectionParams = field(default_factory=DetectionParams)
    association: AssociationParams = field(default_factory=AssociationParams)
    initiation: InitiationParams = field(default_factory=InitiationParams)
    confirmation: ConfirmationParams = field(default_factory=ConfirmationParams)
    keepalive: KeepaliveParams = field(default_factory=KeepaliveParams)
    body: BodyParams = field(default_factory=BodyParams)
    deletion: DeletionParams = field(default_factory=DeletionParams)
    merging: MergingParams = field(default_factory=MergingParams)

    MOVED: ClassVar[dict[str, str]] = {
        **dict.fromkeys(("q", "backward_tolerance"), "tracker.motion"),
        **dict.fromkeys(("step_rate", "min_step_interval", "p_detect", "sigma_along",
                         "sigma_across", "heading_speed", "foot_lead"), "tracker.detection"),
        **dict.fromkeys(("gate_d2", "gate_distance", "clutter", "expected_clutter",
                         "coherency_floor", "clutter_coherency"), "tracker.association"),
        **dict.fromkeys(("velocity_var", "birth_score", "birth_exclusion",
                         "min_birth_existence"), "tracker.initiation"),
        **dict.fromkeys(("confirm_score", "hit_score_cap", "score_max", "min_confirm_hits",
                         "min_step_length", "support_rate", "stand_feet", "confirm_stationary",
                         "start_window", "start_confirm", "walk_distance"),
                        "tracker.confirmation"),
        **dict.fromkeys(("keepalive_radius", "stand_after", "stand_sigma"), "tracker.keepalive"),
        **dict.fromkeys(("body_radius", "body_sigma", "body_min_points"), "tracker.body"),
        **dict.fromkeys(("max_coast", "tentative_coast", "report_coast",
                         "tentative_delete_score"), "tracker.deletion"),
        **dict.fromkeys(("merge_distance", "merge_time", "inline_distance", "inline_across",
                         "inline_age", "duplicate_radius", "duplicate_after",
                         "duplicate_speed"), "tracker.merging"),
    }
    """The keys of the flat ``[tracker]`` table of old and the table each moved to."""

    def __post_init__(self) -> None:
        # the sequential test's thresholds, set in three tables: a track is born
        # between rejection and confirmation
        low = self.deletion.tentative_delete_score
        birth = self.initiation.birth_score
        high = self.confirmation.confirm_score
        check(low < birth < high,
              "need deletion.tentative_delete_score < initiation.birth_score < "
              f"confirmation.confirm_score, got {low}, {birth}, {high}")
