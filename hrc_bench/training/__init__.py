"""Training support: the arguments every baseline script shares (more of training moves here with issue 27)."""
