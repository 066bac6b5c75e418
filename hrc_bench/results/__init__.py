"""Results files: the schema (``schema``), submitting and validating (``submissions``), replaying (``verify``).

Nothing here imports the leaderboard: the leaderboard reads what this package has validated.
"""
