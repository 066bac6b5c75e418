"""HRC/CobotPickPlace-v0: the env, the gesture supervisor and its profiles, the scripted pick and place, the offline datasets."""
