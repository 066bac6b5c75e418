"""HRC/StationAssist-v0 and its small variant (the CNN study): the env and its renderer, the
assembler (human) and its profiles, the oracle and hold policies (expert), the demonstrations D1..D4
and the sitting, the study's CNN and its driver, the leaderboard's training column."""
