"""Evaluation: the protocol's seeds (more of the protocol moves here with issue 27)."""
