"""Simulated humans: one module per kind of human input, named profiles in :mod:`profiles`."""

from __future__ import annotations

from hrc_bench.humans.oracle_acceptor import OracleAcceptor, OracleAcceptorProfile
from hrc_bench.humans.profiles import get_profile, profile_names

__all__ = ["OracleAcceptor", "OracleAcceptorProfile", "get_profile", "profile_names"]
