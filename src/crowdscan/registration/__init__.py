"""Registration of several scanners from their background scans ([C] §3, SPEC.md §2.3).

[C] keeps an overlap between scanners and finds their relative poses by
matching the background scans, from an initial guess given by hand, then
adjusts all poses together.  Here:

1. each scanner's static points are its reference background (the learned
   per-beam background range, a surface seen in 30 % of the scans, so people
   walking during the recording do not disturb it), split by
   :func:`split_cloud` into extended surfaces (walls, furniture) and small
   round *blobs* (legs of people who stood still, poles) replaced by their
   estimated centres (a fixed-radius circle fit to their returns) — two
   scanners see a leg from different sides, so only its centre is common;
2. :func:`register_scans` adds, per time slot, the stance feet of walking
   people seen by two scanners within ``sync_time``: in a room whose
   scanners share little static structure (the hall's adjacent sides share
   none) they are what links the scanners;
3. every pair is aligned by 2-D point-to-line ICP (:func:`icp`, scipy
   ``cKDTree``; blob centres point-to-point, within their time slot) from
   the relative pose of the initial guess, with a shrinking correspondence
   distance and robust scale so that large initial errors (tens of cm,
   several degrees) are pulled in first; a blob match is weighted by the
   inverse covariance of the two centres (beam-quantised bearing, unknown
   leg radius), so it counts in the directions the scanners measure well;
4. pairs with too little overlap, that did not converge, or that disagree
   with the others are dropped, and a least-squares pose graph over the
   rest (``scipy.optimize.least_squares``), each pair weighted by its ICP
   information, gives the poses, with the first scanner (the anchor) held
   at its initial pose so that the result stays in the initial file's fixed
   frame;
5. every pair's ICP is run again from the adjusted poses (pairs whose guess
   was outside the basin now converge) and the adjustment repeated.

Modules: :mod:`~crowdscan.registration.params` (``RegistrationParams``),
:mod:`~crowdscan.registration.clouds` (steps 1–2), :mod:`~crowdscan.registration.icp`
(step 3), :mod:`~crowdscan.registration.posegraph` (step 4) and
:mod:`~crowdscan.registration.solve` (the whole, step 5).
"""

from crowdscan.registration.clouds import Cloud, background_points, split_cloud
from crowdscan.registration.icp import IcpResult, icp
from crowdscan.registration.params import RegistrationParams
from crowdscan.registration.posegraph import PairResult
from crowdscan.registration.solve import (
    REGISTRATION_BACKGROUND,
    Registration,
    pose_error,
    register,
    register_scans,
)

__all__ = [
    "REGISTRATION_BACKGROUND",
    "Cloud",
    "IcpResult",
    "PairResult",
    "Registration",
    "RegistrationParams",
    "background_points",
    "icp",
    "pose_error",
    "register",
    "register_scans",
    "split_cloud",
]
