"""HRC/CobotPickPlace-v0 (the CQL-SAC study): the env, the gesture supervisor (human) and its
profiles, the scripted pick and place (expert), the offline datasets, the CQL-SAC / SAC / BC driver,
the leaderboard's columns."""
