"""Write a :class:`~crowdscan.simulation.core.Simulation` to one output folder.

Files (see ``docs/formats.md``): ``recording.mcap`` (ROS2 LaserScan per
scanner + ``/tf_static``), ``background.mcap`` (the same scanners looking at
the empty scene for :data:`BACKGROUND_SECONDS`, for ``--learn``),
``scanners.toml`` (true poses), ``gt.csv``,
``scene.toml`` (reloadable with ``--scene``) and ``truth.npz`` (which person
each return hit).  Every file is written atomically and byte-reproducibly:
the same seed gives the same bytes.
"""

from __future__ import annotations

import dataclasses
import io
import zipfile
from collections.abc import Iterator
from os import PathLike

import numpy as np

from crowdscan.io.atomic import atomic_write, ensure_dir
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.groundtruth import write_gt_csv
from crowdscan.io.scanners import write_scanners_toml
from crowdscan.simulation.core import Progress, Simulation, run_scene
from crowdscan.tomlio import dumps_toml
from crowdscan.types import Scan

FIXED_FRAME = "world"
BACKGROUND_SECONDS = 3.0  # of empty scene: comfortably above the reference's min_scans at 10 Hz
_EPOCH = (1980, 1, 1, 0, 0, 0)  # fixed zip member time: reproducible bytes


def truth_arrays(sim: Simulation) -> dict[str, np.ndarray]:
    """The arrays of ``truth.npz``.

    ``hit_id_<k>`` (n_scans_k, n_beams_k) int16 (int32 if ids need it): per
    scan of scanner ``k`` (scanners.toml order) and beam, the person id hit,
    −1 static scene, −2 no return; ``stamp_ns_<k>`` (n_scans_k,) int64;
    ``scanner_names`` (S,) str; ``frames`` (F, S) int64: per frame the scan
    number of each scanner within its topic (−1: none).
    """
    big = max((int(h.max()) for h in sim.hit_id if h.size), default=0) > np.iinfo(np.int16).max
    dtype = np.int32 if big else np.int16
    out: dict[str, np.ndarray] = {"scanner_names": np.array([s.name for s in sim.scanners])}
    for k in range(len(sim.scanners)):
        idx = np.flatnonzero(sim.scanner_index == k)
        n_beams = sim.scanners[k].n_beams
        hits = [sim.hit_id[i] for i in idx.tolist()]
        out[f"hit_id_{k}"] = (np.stack(hits).astype(dtype) if hits
                              else np.zeros((0, n_beams), dtype))
        out[f"stamp_ns_{k}"] = np.array([sim.scans[i].stamp_ns for i in idx.tolist()], np.int64)
    frames = np.array(sim.frames, np.int64).reshape(-1, len(sim.scanners))
    local = np.full_like(frames, -1)
    for f, row in enumerate(frames):
        for k, i in enumerate(row.tolist()):
            if i >= 0:
                local[f, k] = sim.scans[i].index
    out["frames"] = local
    return out


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An ``.npz`` (readable by ``numpy.load``) with fixed member times, so bytes repeat."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(array), allow_pickle=False)
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def read_truth(path: str | PathLike[str]) -> dict[str, np.ndarray]:
    """Load ``truth.npz`` into a dict of arrays."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def background_scans(sim: Simulation) -> list[Scan]:
    """The scanners of ``sim`` looking at its scene with nobody in it.

    What a user records before opening the doors, to learn the reference
    background from (``--learn background.mcap``) instead of from a crowd
    that may stand still through the learning window.
    """
    scene = sim.scene
    empty = dataclasses.replace(scene, people=dataclasses.replace(
        scene.people, source="crowd", count=0, min_present=0))
    return run_scene(empty, BACKGROUND_SECONDS, sim.seed + 1).scans


def write_simulation(sim: Simulation, out_dir: str | PathLike[str],
                     progress: Progress | None = None) -> None:
    """Write all output files of ``sim`` into ``out_dir`` (created if needed).

    ``progress(done, total)`` is called over the scans as they are written.
    """
    out = ensure_dir(out_dir)
    total = len(sim.scans)

    def scans() -> Iterator[Scan]:
        for n, scan in enumerate(sim.scans):
            if progress is not None and (n % 256 == 0 or n == total - 1):
                progress(n + 1, total)
            yield scan

    write_recording(out / "recording.mcap", sim.scanners, scans(), fixed_frame=FIXED_FRAME)
    write_recording(out / "background.mcap", sim.scanners, background_scans(sim),
                    fixed_frame=FIXED_FRAME)
    write_scanners_toml(out / "scanners.toml", sim.scanners, FIXED_FRAME)
    write_gt_csv(out / "gt.csv", sim.gt)
    header = (f"# crowdscan simulation scene ({sim.scene.name}); "
              f"simulated {sim.duration:g} s with seed {sim.seed}\n")
    atomic_write(out / "scene.toml", header + dumps_toml(sim.scene.to_dict()))
    atomic_write(out / "truth.npz", npz_bytes(truth_arrays(sim)))
