"""HRC/WarehouseCollect-v0 (the Hu-bot study): the env and its MJCF, the joystick helper (human)
and its profiles, the scripted collector (expert), the TD3 Setup I / II driver, the leaderboard's
training column."""
