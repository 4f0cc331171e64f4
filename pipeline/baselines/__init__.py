"""Baselines the paper compares against (mplt: Yang et al.'s four-pinhole-camera tracker)."""
