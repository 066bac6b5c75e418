"""HRC/TeleopAssist-v0 and its pick-and-place variant (the TQC study): the env, the teleop partner
(human) and its profiles, the scripted guidance (expert), the arbitration (fusion), DTW, the TQC + HER
driver."""
