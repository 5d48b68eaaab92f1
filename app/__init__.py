"""Calibrate: crowdsourced capability-calibration studies with REMP demonstrations."""

__version__ = "0.1.0"
