"""Simulated crowds seen by N laser scanners, with exact ground truth.

``simulate("hall", duration=60, seed=1)`` runs a preset; ``write_simulation(sim,
folder)`` stores the recording, scanners, scene and ground truth in one folder.
"""

from __future__ import annotations

from os import PathLike

from crowdscan.errors import ConfigError
from crowdscan.simulation.core import Progress, Simulation, assemble_frames, run_scene
from crowdscan.simulation.presets import PRESETS, preset
from crowdscan.simulation.scene import Scene, load_scene
from crowdscan.simulation.sensor import NO_RETURN, STATIC
from crowdscan.simulation.writer import write_simulation

__all__ = [
    "NO_RETURN",
    "PRESETS",
    "STATIC",
    "Scene",
    "Simulation",
    "assemble_frames",
    "load_scene",
    "make_scene",
    "run_scene",
    "simulate",
    "write_simulation",
]


def make_scene(preset_name: str, *, people: int | None = None, scanners: int | None = None,
               scene: str | PathLike[str] | None = None) -> Scene:
    """The scene a :func:`simulate` call would run (preset, or a scene TOML file)."""
    if scene is not None:
        s = load_scene(scene)
        if people is not None or scanners is not None:
            raise ConfigError("--people/--scanners cannot be combined with a scene file; "
                              "edit the file instead")
        return s
    return preset(preset_name, people, scanners)


def simulate(preset: str, *, duration: float, seed: int, people: int | None = None,
             scanners: int | None = None, scene: str | PathLike[str] | None = None,
             progress: Progress | None = None) -> Simulation:
    """Run a preset (or a scene file) in memory.

    Parameters
    ----------
    preset : str
        One of :data:`PRESETS`: ``hall``, ``lab``, ``corridor``, ``crowd``
        (ignored when ``scene`` is given).
    duration : float
        Seconds, > 0.
    seed : int
        Same seed → identical simulation.
    people, scanners : int, optional
        Override the preset's crowd size / number of scanners.
    scene : path, optional
        A scene TOML file instead of a preset.
    progress : callable, optional
        ``progress(done, total)`` over scans.

    Raises
    ------
    ConfigError
        Unknown preset, bad scene, duration ≤ 0, more people than fit.
    InputError
        Unreadable trajectory file.
    """
    return run_scene(make_scene(preset, people=people, scanners=scanners, scene=scene),
                     duration, seed, progress=progress)
