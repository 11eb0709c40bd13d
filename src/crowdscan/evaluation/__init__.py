"""Evaluation of detection, counting and tracking against ground truth."""
