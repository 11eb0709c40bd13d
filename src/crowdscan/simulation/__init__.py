"""Simulated crowds seen by N laser scanners, with exact ground truth.

``simulate("hall", duration=60, seed=1)`` runs a preset; ``simulate("random",
seed=1003, mode="bodies")`` a scene of the randomised family
(:mod:`.family`); ``write_simulation(sim, folder)`` stores the recording,
scanners, scene and ground truth in one folder.
"""

from __future__ import annotations

from os import PathLike

from crowdscan.errors import ConfigError
from crowdscan.simulation.core import Progress, Simulation, assemble_frames, run_scene
from crowdscan.simulation.family import random_scene
from crowdscan.simulation.presets import PRESETS, preset
from crowdscan.simulation.scene import Scene, load_scene
from crowdscan.simulation.sensor import NO_RETURN, STATIC
from crowdscan.simulation.writer import write_simulation

FAMILY = "random"
"""The preset name of the randomised family (its seed draws the scene)."""

__all__ = [
    "FAMILY",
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
               scene: str | PathLike[str] | None = None, seed: int = 0, mode: str | None = None,
               dense: bool = False) -> Scene:
    """The scene a :func:`simulate` call would run (preset, family or a scene TOML file).

    ``seed``, ``mode`` and ``dense`` choose the scene of the family
    (:data:`FAMILY`); the presets have their own mode and take none of them.
    """
    if scene is not None:
        s = load_scene(scene)
        if people is not None or scanners is not None:
            raise ConfigError("--people/--scanners cannot be combined with a scene file; "
                              "edit the file instead")
        if mode is not None or dense:
            raise ConfigError("--mode/--dense apply only to the randomised family "
                              f"({FAMILY!r}); a scene file has its own mode")
        return s
    if preset_name == FAMILY:
        if people is not None or scanners is not None:
            raise ConfigError(f"--people/--scanners do not apply to {FAMILY!r}: its seed "
                              "draws them")
        return random_scene(seed, "legs" if mode is None else mode, dense=dense).scene
    if preset_name in PRESETS and (mode is not None or dense):
        raise ConfigError(f"--mode/--dense apply only to the randomised family ({FAMILY!r}); "
                          f"preset {preset_name!r} has its own mode")
    if preset_name not in PRESETS:
        raise ConfigError(f"unknown preset {preset_name!r} "
                          f"(known: {', '.join((*PRESETS, FAMILY))})")
    return preset(preset_name, people, scanners)


def simulate(preset: str, *, duration: float, seed: int, people: int | None = None,
             scanners: int | None = None, scene: str | PathLike[str] | None = None,
             mode: str | None = None, dense: bool = False,
             progress: Progress | None = None) -> Simulation:
    """Run a preset, a scene of the family, or a scene file in memory.

    Parameters
    ----------
    preset : str
        One of :data:`PRESETS` (``hall``, ``lab``, ``corridor``, ``crowd``) or
        :data:`FAMILY` (``random``); ignored when ``scene`` is given.
    duration : float
        Seconds, > 0.
    seed : int
        Same seed → identical simulation (for ``random`` also the same scene).
    people, scanners : int, optional
        Override the preset's crowd size / number of scanners.
    scene : path, optional
        A scene TOML file instead of a preset.
    mode : {"legs", "bodies"}, optional
        ``random`` only (default legs).
    dense : bool
        ``random`` only: the dense sub-family (4 corner scanners, 0.3–0.4 /m²).
    progress : callable, optional
        ``progress(done, total)`` over scans.

    Raises
    ------
    ConfigError
        Unknown preset, bad scene, duration ≤ 0, more people than fit, options
        that do not apply.
    InputError
        Unreadable trajectory file.
    """
    sc = make_scene(preset, people=people, scanners=scanners, scene=scene, seed=seed,
                    mode=mode, dense=dense)
    return run_scene(sc, duration, seed, progress=progress)
