"""HRC/LetterAssembly-v0: the env and its vector env, the oracle acceptor and its profiles, the expert, the demonstrations, the DQfD driver."""
