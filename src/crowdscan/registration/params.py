"""The parameters of registration: pairwise ICP, blob centres and the pose adjustment."""

from __future__ import annotations

from dataclasses import dataclass

from crowdscan.params import check


@dataclass(frozen=True)
class RegistrationParams:
    """Parameters of pairwise ICP and the pose adjustment.

    Parameters
    ----------
    max_correspondence : float
        Initial correspondence distance, metres (default 2.0): must exceed the
        initial guess's error at the far points (5° at 20 m is 1.7 m).
    final_correspondence : float
        Nearest-neighbour distance the schedule shrinks to, metres (default
        0.5).  Far walls are sampled sparsely (0.5° at 20 m is 17 cm, much more
        at grazing incidence), so the neighbour may lie well along the line;
        what must be small is the distance *to the line*:
    line_distance : float
        Largest point-to-line distance of a match that counts for the final
        overlap and RMS, metres (default 0.05); during the iterations it is
        the floor of the Cauchy weight's scale.  It also drops the matches of
        small objects seen from opposite sides (people who stood still in the
        learning window: a foot is ~10 cm wide).
    shrink : float
        Factor applied to the correspondence distance per iteration (default 0.8).
    iterations : int
        Most ICP iterations per pair (default 100).
    tolerance : float
        Convergence: pose update below this (metres, and radians × 1 m) at the
        final correspondence distance (default 1e-6).
    normal_neighbours : int
        Neighbours used to fit each target point's line normal (default 6).
    cluster_gap : float
        A range jump between neighbouring beams larger than this starts a new
        cluster, metres (default 0.2); see :func:`split_cloud`.
    blob_depth : float
        A blob's neighbouring beams must see at least this much farther
        (default 0.3 m).
    blob_extent : float
        Clusters at most this wide are blobs (default 0.25 m: a leg, a pole).
    blob_radius : float
        Assumed radius of a blob, to move its visible side to its centre
        (default 0.055 m, a leg).
    blob_distance : float
        Largest centre distance of a blob match that counts at the end
        (default 0.1 m).
    blob_weight : float
        Weight of two isotropic ``blob_along_sd`` centres matched, relative
        to one line point (default 0.5).  A line point has ~1 cm of range
        noise; a blob match, 2–5 cm and the same beams for a whole stance, so
        a small weight keeps the legs from bending what shared walls
        determine (yaw, across the walls).  Too small, and the line points
        that are not walls (a scanner housing against a wall, people standing
        at it) take over the along-wall direction (0.5: the smallest worst
        scanner error on hall; at 0.05 the hall's leg-only pairs follow stray
        line matches).
    min_blobs : int
        A pair without enough common lines still overlaps with this many
        matched blobs (default 6; the hall's scanners on adjacent sides share
        no wall at all, only the people who stood still).
    sync_time : float
        Moving legs of two scanners are matched when their scans are at most
        this far apart, seconds (default 0.02; a stance foot stands still,
        a swing foot's mismatch is cut by the robust weights).
    stance_distance : float
        A moving leg is used only when its centre moved at most this much
        since the same scanner's previous scan (default 0.01 m: stance feet).
    max_slots : int
        At most this many time slots of moving legs per pair (default 400).
    min_points : int
        Fewest matched line points for a pair to overlap by its lines
        (default 30).
    min_overlap : float
        Fewest fraction of the smaller cloud matched within
        ``final_correspondence`` and ``line_distance`` at convergence
        (default 0.1).
    max_rms : float
        Largest accepted point-to-line RMS of a pair, metres (default 0.05).
    max_blob_rms : float
        Largest accepted RMS of the blob-centre distances of a pair that
        overlaps by its blobs only, metres (default 0.08: far legs get one
        return each, and their centres scatter by about their radius across
        the ray).
    sigma_xy, sigma_yaw : float
        Nominal pair uncertainty in the pose graph (metres, radians; defaults
        0.01 and 0.002): the robust first adjustment and the outlier test
        weigh every accepted pair the same with them; the final adjustment
        (``use_information``) scales the information so that the strongest
        pair weighs like ``sigma_xy``.
    use_information : bool
        Weight the pairs of the final adjustment by their ICP information
        matrices (default True) instead of ``sigma_xy``/``sigma_yaw``.
    outlier_sigmas : float
        A pair further than this many sigmas from the robust adjustment is
        dropped as a wrong ICP minimum (default 5).
    blob_covariance : bool
        Weight each blob match by the inverse of its modelled covariance
        (default True; False = isotropic, ``blob_weight`` each), see
        :func:`blob_weights`.
    blob_along_sd : float
        Standard deviation of a blob centre along its scanner's ray, metres
        (default 0.015: range noise plus the leg-radius spread).
    blob_bearing_sd : float
        Across the ray, the centre's standard deviation per metre of range
        (default 0.0025: a 0.5° beam spacing over √12), for clouds that do not
        carry their scanner's own (:func:`split_cloud` sets the scanner's
        angle increment over √12) …
    blob_lateral_min, blob_lateral_max : float
        … clipped to this interval, metres (defaults 0.005 and 0.032: beyond
        ~13 m a leg gets one return and its centre is anywhere within its
        radius, ρ/√3).
    blob_radius_sd : float
        Spread of real leg radii about ``blob_radius``, metres (default 0.009,
        4–7 cm): a wrong radius moves both centres along their rays, so the
        difference of two scanners' centres is uncertain along ``u_i − u_j``.
    blob_fit : bool
        Refine each blob centre by a fixed-radius circle fit to its returns
        (default True), see :func:`fit_circles` …
    blob_fit_returns : int
        … if it has at most this many returns (default 4; with more, the
        mean of the returns is already between the beams, and the fixed
        radius of the fit, wrong by up to 1.5 cm, would bend the arc).
    blob_range_sd : float
        Range noise assumed by that fit, metres (default 0.01).
    second_pass : bool
        Run every pair's ICP again from the adjusted poses and adjust again
        (default True): a pair whose initial guess was outside its basin (two
        scanners 30 m apart with 10° of relative yaw error) is then registered
        too.
    """

    max_correspondence: float = 2.0
    final_correspondence: float = 0.5
    line_distance: float = 0.05
    shrink: float = 0.8
    iterations: int = 100
    tolerance: float = 1e-6
    normal_neighbours: int = 6
    cluster_gap: float = 0.2
    blob_extent: float = 0.25
    blob_radius: float = 0.055
    blob_depth: float = 0.3
    blob_distance: float = 0.1
    blob_weight: float = 0.5
    min_blobs: int = 6
    sync_time: float = 0.02
    stance_distance: float = 0.01
    max_slots: int = 400
    min_points: int = 30
    min_overlap: float = 0.1
    max_rms: float = 0.05
    max_blob_rms: float = 0.08
    sigma_xy: float = 0.01
    sigma_yaw: float = 0.002
    outlier_sigmas: float = 5.0
    use_information: bool = True
    blob_covariance: bool = True
    second_pass: bool = True
    blob_fit: bool = True
    blob_fit_returns: int = 4
    blob_range_sd: float = 0.01
    blob_along_sd: float = 0.015
    blob_bearing_sd: float = 0.0025
    blob_lateral_min: float = 0.005
    blob_lateral_max: float = 0.032
    blob_radius_sd: float = 0.009

    def __post_init__(self) -> None:
        check(self.max_correspondence >= self.final_correspondence > 0.0,
              f"max_correspondence = {self.max_correspondence} and final_correspondence = "
              f"{self.final_correspondence} must satisfy max >= final > 0")
        check(self.line_distance > 0.0, f"line_distance = {self.line_distance} must be > 0")
        check(0.0 < self.shrink <= 1.0, f"shrink = {self.shrink} must be in (0, 1]")
        check(self.iterations >= 1, f"iterations = {self.iterations} must be >= 1")
        check(self.tolerance > 0.0, f"tolerance = {self.tolerance} must be > 0")
        check(self.normal_neighbours >= 2,
              f"normal_neighbours = {self.normal_neighbours} must be >= 2")
        check(self.cluster_gap > 0.0 and self.blob_extent >= 0.0 and self.blob_radius >= 0.0
              and self.blob_depth >= 0.0,
              f"cluster_gap = {self.cluster_gap}, blob_extent = {self.blob_extent}, "
              f"blob_radius = {self.blob_radius}, blob_depth = {self.blob_depth}: must be "
              f"> 0, >= 0, >= 0, >= 0")
        check(self.blob_distance > 0.0 and self.blob_weight >= 0.0,
              f"blob_distance = {self.blob_distance} must be > 0 and blob_weight = "
              f"{self.blob_weight} >= 0")
        check(self.sync_time >= 0.0 and self.max_slots >= 1,
              f"sync_time = {self.sync_time} must be >= 0 and max_slots = {self.max_slots} >= 1")
        check(self.min_blobs >= 1, f"min_blobs = {self.min_blobs} must be >= 1")
        check(self.min_points >= 3, f"min_points = {self.min_points} must be >= 3")
        check(0.0 <= self.min_overlap <= 1.0,
              f"min_overlap = {self.min_overlap} must be in [0, 1]")
        check(self.max_rms > 0.0, f"max_rms = {self.max_rms} must be > 0")
        check(self.blob_fit_returns >= 1,
              f"blob_fit_returns = {self.blob_fit_returns} must be >= 1")
        check(self.max_blob_rms > 0.0, f"max_blob_rms = {self.max_blob_rms} must be > 0")
        check(self.outlier_sigmas > 0.0, f"outlier_sigmas = {self.outlier_sigmas} must be > 0")
        check(self.blob_along_sd > 0.0 and self.blob_bearing_sd >= 0.0
              and 0.0 < self.blob_lateral_min <= self.blob_lateral_max
              and self.blob_radius_sd >= 0.0 and self.blob_range_sd > 0.0,
              f"blob_along_sd = {self.blob_along_sd}, blob_bearing_sd = {self.blob_bearing_sd}, "
              f"blob_lateral_min = {self.blob_lateral_min}, blob_lateral_max = "
              f"{self.blob_lateral_max}, blob_radius_sd = {self.blob_radius_sd}, "
              f"blob_range_sd = {self.blob_range_sd}: must be > 0, >= 0, 0 < min <= max, "
              f">= 0, > 0")
        check(self.sigma_xy > 0.0 and self.sigma_yaw > 0.0,
              f"sigma_xy = {self.sigma_xy}, sigma_yaw = {self.sigma_yaw} must be > 0")

