"""Named human profiles per human kind, and their train / held-out test split.

Names follow the simulated-teacher pattern: ``oracle`` is perfect; suffixes give explicit
rates (``mistake-0.1`` errs in 10% of responses, ``impatient-2`` fetches the part after two
rejections in a row, ``prefers-robotics-0.8`` chooses ROBOTICS 80% of the time). Any name
of those forms is accepted; the named sets below are what task cards refer to.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from hrc_bench.humans.oracle_acceptor import OracleAcceptorProfile

KINDS = ("oracle_acceptor",)

NAMED: dict[str, tuple[str, ...]] = {
    "oracle_acceptor": (
        "oracle",
        "mistake-0.05",
        "mistake-0.1",
        "mistake-0.2",
        "impatient-2",
        "impatient-3",
        "prefers-robotics",
        "prefers-infotech-0.8",
    ),
}

_PATTERNS: dict[str, list[tuple[re.Pattern[str], Callable[[re.Match[str]], dict[str, Any]]]]] = {
    "oracle_acceptor": [
        (re.compile(r"oracle"), lambda m: {}),
        (re.compile(r"mistake-(0(?:\.\d+)?|1(?:\.0+)?)"), lambda m: {"mistake_rate": float(m[1])}),
        (re.compile(r"impatient-([1-9]\d*)"), lambda m: {"impatience": int(m[1])}),
        (
            re.compile(r"prefers-([a-z]+)(?:-(0(?:\.\d+)?|1(?:\.0+)?))?"),
            lambda m: {"preferred_product": m[1].upper(), "preference": float(m[2] or 0.8)},
        ),
    ],
}

Profile = OracleAcceptorProfile


def profile_names(kind: str = "oracle_acceptor") -> tuple[str, ...]:
    """The named profiles of a human kind."""
    if kind not in NAMED:
        raise ValueError(f"unknown human kind {kind!r}; known kinds: {', '.join(KINDS)}")
    return NAMED[kind]


def get_profile(human: str | Profile, kind: str = "oracle_acceptor") -> Profile:
    """Resolve a profile name (or pass a profile through) for a human kind.

    Raises a one-line ``ValueError`` listing the known profiles when the name is unknown.
    """
    if isinstance(human, OracleAcceptorProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(
            f"human must be a profile name or an OracleAcceptorProfile, got {type(human).__name__}"
        )
    for pattern, params in _PATTERNS[kind]:
        match = pattern.fullmatch(human)
        if match:
            return OracleAcceptorProfile(name=human, **params(match))
    raise ValueError(
        f"unknown human profile {human!r} for {kind}; known profiles: {', '.join(profile_names(kind))} "
        "(or mistake-P, impatient-K, prefers-WORD[-P])"
    )
