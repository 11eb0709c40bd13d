"""Track management around a pluggable association ([C] §6, SPEC.md §5.6).

One :class:`Tracker` follows every person of a recording; its
:meth:`Tracker.step` is the seven steps of ``docs/architecture.md``, each one
call into a small component with its own table of parameters:

1. time and prediction — :mod:`.motion` (``[tracker.motion]``); stale
   tracks end first — :mod:`.deletion` (``[tracker.deletion]``);
2. per-target ``P_D`` and the foot model — :mod:`.detection`
   (``[tracker.detection]``);
3. the association problem — :mod:`.problem` (``[tracker.association]``),
   solved by the strategy; hits score — :mod:`.confirmation`;
4. keep-alive of standing people — :mod:`.keepalive` (``[tracker.keepalive]``);
5. body centres from the frame's points — :mod:`.body` (``[tracker.body]``);
6. confirmation — :mod:`.confirmation` (``[tracker.confirmation]``),
   duplicates — :mod:`.merging` (``[tracker.merging]``), failed tentative
   tracks — :mod:`.deletion`, births — :mod:`.initiation`
   (``[tracker.initiation]``);
7. the report of confirmed tracks with recent support — :mod:`.deletion`.

The tracks are one :class:`~.store.TrackStore` (structure of arrays);
:class:`~crowdscan.types.Track` objects are only built on request
(:meth:`Tracker.tracks`).  The association strategy (default
:class:`~crowdscan.tracking.association.IndependentMAP`;
:class:`~crowdscan.tracking.rbmcdaf.RBMCDAF`) decides who took which
measurement; the tracker manages tracks only from its result.
"""

from crowdscan.tracking.tracker.body import BodyParams
from crowdscan.tracking.tracker.confirmation import ConfirmationParams
from crowdscan.tracking.tracker.deletion import DeletionParams
from crowdscan.tracking.tracker.detection import DetectionParams
from crowdscan.tracking.tracker.initiation import InitiationParams
from crowdscan.tracking.tracker.keepalive import KeepaliveParams
from crowdscan.tracking.tracker.merging import MergingParams
from crowdscan.tracking.tracker.motion import MotionParams
from crowdscan.tracking.tracker.params import TrackerParams
from crowdscan.tracking.tracker.problem import AssociationParams
from crowdscan.tracking.tracker.store import TrackStore
from crowdscan.tracking.tracker.tracker import Tracker

__all__ = [
    "AssociationParams",
    "BodyParams",
    "ConfirmationParams",
    "DeletionParams",
    "DetectionParams",
    "InitiationParams",
    "KeepaliveParams",
    "MergingParams",
    "MotionParams",
    "TrackStore",
    "Tracker",
    "TrackerParams",
]
