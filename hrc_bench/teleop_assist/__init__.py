"""HRC/TeleopAssist-v0 and its pick-and-place variant: the env, the teleop partner and its profiles, arbitration (fusion), DTW, the TQC + HER driver."""
