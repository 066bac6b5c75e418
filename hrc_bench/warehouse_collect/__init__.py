"""HRC/WarehouseCollect-v0: the env, the joystick helper and its profiles, the scripted collector, the TD3 stages driver."""
