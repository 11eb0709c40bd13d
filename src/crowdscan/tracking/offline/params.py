"""Parameters of the offline stage (``[tracking.offline]``)."""

from __future__ import annotations

from dataclasses import dataclass

from crowdscan.params import non_negative, positive


@dataclass(frozen=True)
class OfflineParams:
    """Whole-recording tracking after the causal tracker (``[tracking.offline]``).

    Parameters
    ----------
    enabled : bool
        Run the stage: ``crowdscan track`` writes its stitched, smoothed
        trajectories (default True; ``--causal`` = False, the causal
        tracker's rows as they were reported).
    trim_coast : bool
        Drop each tracklet's last rows that the filter only predicted, no
        measurement after them (default True): the causal tracker reports a
        track for ``report_coast`` after it lost its person, and offline
        nothing confirms them — three in four of those rows are off the
        person.
    max_gap : float
        Longest time from a tracklet's end to the start of another that it
        may be linked to, seconds (default 3.0).
    gate : float
        Largest squared Mahalanobis distance (4 degrees of freedom:
        position and velocity) of a tracklet's start from the prediction of
        the other's end across the gap (default 16; χ²₄ 99.7 %).
    new_density : float
        Density of the position of a person no tracklet saw before, people
        per m² (default 0.02): with ``speed_sigma`` the likelihood a link
        must beat.
    speed_sigma : float
        Spread of such a person's velocity, m/s (default 1.0).
    gap_cost : float
        Log-likelihood a link loses per second of its gap (default 0.5): an
        occlusion is the less likely the longer it lasts.
    max_fill : float
        Longest gap of a person filled with interpolated rows, seconds
        (default 0.5; 0 = none): a longer one keeps the identity across it,
        without rows (across longer gaps the filled rows were off the person
        often enough to add false positives in dense crowds).
    contact_distance : float
        Two tracklets closer than this are in contact, metres: they are cut
        at their closest approach and the pieces relinked straight on or
        crossed over (default 0.5; 0 = never).
    bridge : float
        Holes in a contact up to this long are joined, seconds (default 0.2).
    max_contact : float
        Contacts longer than this are not cut, seconds (default 3.0).
    handover_distance : float
        A track that goes on within this of where another starts or ends is
        cut there, metres (default 1.0; 0 = never).
    handover_window : float
        The link states at a handover are taken this long before and after
        it, seconds (default 1.0).
    keep_bonus : float
        Log-likelihood by which the causal tracker's own continuation across
        a contact is preferred to crossing over (default 1.0): it decided
        with every measurement, the relink only from the motion on either
        side.  A continuation that passes the link test itself (``gate``, a
        positive score) is never broken (:mod:`.linking`).
    end_speed_sigma : float
        Velocity spread added to a tracklet's end state before it is
        predicted across a gap, m/s (default 0.5): a track ends because its
        filter lost the person, and its last velocity is the least sure
        (drawn off by a neighbour's points, or lagging a person who stopped).
    lead_in : float
        Each person's first frames before their first row are filled, up to
        this long, seconds (default 0.4; 0 = none): the causal tracker
        reports a track only once it is confirmed, the start is known
        offline.  The rows (flagged ``interpolated``) are the smoothed start
        run back along its velocity.
    lead_life : float
        Only a person whose first tracklet lasts at least this long gets a
        lead-in, seconds (default 3.0): short tracklets are the false ones.
    """

    enabled: bool = True
    trim_coast: bool = True
    max_gap: float = 3.0
    gate: float = 16.0
    new_density: float = 0.02
    speed_sigma: float = 1.0
    gap_cost: float = 0.5
    max_fill: float = 0.5
    contact_distance: float = 0.5
    bridge: float = 0.2
    max_contact: float = 3.0
    handover_distance: float = 1.0
    handover_window: float = 1.0
    keep_bonus: float = 1.0
    end_speed_sigma: float = 0.5
    lead_in: float = 0.4
    lead_life: float = 3.0

    def __post_init__(self) -> None:
        positive(self, "max_gap", "gate", "new_density", "speed_sigma")
        non_negative(self, "gap_cost", "max_fill", "contact_distance", "bridge", "max_contact",
                     "handover_distance", "handover_window", "keep_bonus", "end_speed_sigma",
                     "lead_in", "lead_life")
