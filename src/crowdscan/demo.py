"""The demo's former import path: :mod:`crowdscan.app.demo` (``crowdscan demo``) now holds it."""

from crowdscan.app.demo import DemoParams, DemoResult, RunResult, run_demo

__all__ = ["DemoParams", "DemoResult", "RunResult", "run_demo"]
