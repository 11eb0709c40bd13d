"""One library function per command: what ``crowdscan COMMAND`` does, without printing.

Every function takes the effective :class:`~crowdscan.config.Config` (where
the command has one) and paths, plus the few facts of a run that are not
configuration (the recording, ``learn``, the scanner poses, the output
folder); it writes its results folder completely or not at all, returns a
small summary, and reports progress through a ``progress(stage, done,
total)`` callback.  The CLI parses, builds the configuration (file + flag
overrides), calls one of these and prints.

=======================  ================================================
``crowdscan track``      :func:`track` (observers see every step)
``crowdscan count``      :func:`count`
``crowdscan detect``     :func:`detect`
``crowdscan foreground`` :func:`foreground`
``crowdscan register``   :func:`register`
``crowdscan evaluate``   :func:`evaluate`, :func:`evaluate_count`,
                         :func:`evaluate_detection`, :func:`evaluate_leg_tracker`
``crowdscan info``       :func:`info`
``crowdscan simulate``   :func:`simulate`
``crowdscan export``     :func:`export`
``crowdscan plot``       :func:`crowdscan.app.figures.plot`
``crowdscan demo``       :func:`crowdscan.app.demo.run_demo`
``crowdscan analyze``    :func:`crowdscan.app.analyze.analyze`
``crowdscan batch``      :func:`crowdscan.app.batch.batch` (on Dask)
=======================  ================================================

The last four import matplotlib: import their modules directly.
"""

from crowdscan.app.background import ForegroundSummary, foreground
from crowdscan.app.common import Progress
from crowdscan.app.counting import CountSummary, count
from crowdscan.app.detection import DetectSummary, detect
from crowdscan.app.evaluation import evaluate, evaluate_count, evaluate_detection
from crowdscan.app.legtracker import evaluate_leg_tracker
from crowdscan.app.recordings import SimulateSummary, export, info, simulate
from crowdscan.app.registration import RegisterSummary, register
from crowdscan.app.tracking import FusedCount, StepObserver, TrackSummary, track

__all__ = [
    "CountSummary",
    "DetectSummary",
    "ForegroundSummary",
    "FusedCount",
    "Progress",
    "RegisterSummary",
    "SimulateSummary",
    "StepObserver",
    "TrackSummary",
    "count",
    "detect",
    "evaluate",
    "evaluate_count",
    "evaluate_detection",
    "evaluate_leg_tracker",
    "export",
    "foreground",
    "info",
    "register",
    "simulate",
    "track",
]
