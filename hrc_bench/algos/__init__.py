"""Algorithms stable-baselines3 lacks, as SB3 subclasses: one module per algorithm."""
