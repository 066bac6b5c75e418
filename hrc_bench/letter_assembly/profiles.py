"""HRC/LetterAssembly-v0's named oracle-acceptor profiles, and the names the card may use.

Names follow the simulated-teacher pattern: ``oracle`` is perfect; suffixes give explicit
rates (``mistake-0.1`` errs in 10% of responses, ``impatient-2`` fetches the part after two
rejections in a row, ``prefers-robotics-0.8`` chooses ROBOTICS 80% of the time,
``changes-word-2`` wants the rest of another product once 2 parts are assembled). Any name
of those forms is accepted; :data:`NAMES` is what the task card refers to. Each number
must be in its parameter's range, stated in :class:`~hrc_bench.letter_assembly.human.OracleAcceptorProfile`'s
docstring (a one-line ``ValueError`` says which range otherwise).
"""

from __future__ import annotations

import re

from hrc_bench.humans.profiles import Patterns, parameters
from hrc_bench.humans.ranges import short_repr
from hrc_bench.letter_assembly.human import OracleAcceptorProfile

NAMES: tuple[str, ...] = (
    "oracle",
    "mistake-0.05",
    "mistake-0.1",
    "mistake-0.2",
    "impatient-2",
    "impatient-3",
    "prefers-robotics",
    "prefers-infotech-0.8",
    "changes-word-2",
    "changes-word-4",
)

_PATTERNS: Patterns = [
    (re.compile(r"oracle"), lambda m: {}),
    (re.compile(r"mistake-(0(?:\.\d+)?|1(?:\.0+)?)"), lambda m: {"mistake_rate": float(m[1])}),
    (re.compile(r"impatient-([1-9]\d*)"), lambda m: {"impatience": int(m[1])}),
    (
        re.compile(r"prefers-([a-z]+)(?:-(0(?:\.\d+)?|1(?:\.0+)?))?"),
        lambda m: {"preferred_product": m[1].upper(), "preference": float(m[2] or 0.8)},
    ),
    (re.compile(r"changes-word-([1-9]\d*)"), lambda m: {"changes_word_at": int(m[1])}),
]


def get_profile(human: str | OracleAcceptorProfile) -> OracleAcceptorProfile:
    """Resolve a profile name (or pass a profile through).

    Raises a one-line ``ValueError`` listing the known profiles when the name is unknown.
    """
    if isinstance(human, OracleAcceptorProfile):
        return human
    if not isinstance(human, str):
        raise TypeError(
            f"human must be a profile name or an OracleAcceptorProfile, got {type(human).__name__}"
        )
    params = parameters(human, _PATTERNS)
    if params is not None:
        return OracleAcceptorProfile(name=human, **params)
    raise ValueError(
        f"unknown human profile {short_repr(human)} for oracle_acceptor; known profiles: {', '.join(NAMES)} "
        "(or mistake-P, impatient-K, prefers-WORD[-P], changes-word-K)"
    )


get = get_profile
