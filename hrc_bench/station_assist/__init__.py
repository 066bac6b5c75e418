"""HRC/StationAssist-v0 and its small variant: the env and its renderer, the assembler and its profiles, the demonstrations, the study's CNN."""
