"""Track management around a pluggable association ([C] §6, SPEC.md §5.6).

One :class:`Tracker` follows every person of a recording; its
:meth:`Tracker.step` is the seven steps of ``docs/architecture.md``, each one
call into a small component with its own table of parameters:

=====================  ===========================  =========================
step                   component                    table
=====================  ===========================  =========================
1 time, prediction     :mod:`.motion`               ``[tracker.motion]``
2 P_D, foot model      :mod:`.detection`            ``[tracker.detection]``
3 association          :mod:`.problem`              ``[tracker.association]``
4 keep-alive           :mod:`.keepalive`            ``[tracker.keepalive]``
5 body centres         :mod:`.body`                 ``[tracker.body]``
6 score, confirmation  :mod:`.confirmation`         ``[tracker.confirmation]``
6 duplicates           :mod:`.merging`              ``[tracker.merging]``
6 births               :mod:`.initiation`           ``[tracker.initiation]``
1, 6, 7 expiry, report :mod:`.deletion`             ``[tracker.deletion]``
=====================  ===========================  =========================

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
