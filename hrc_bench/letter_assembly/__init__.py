"""HRC/LetterAssembly-v0 (the TLPC / DQfD study): the env and its vector env, the oracle acceptor
(human) and its profiles, the scripted expert, the teaching-phase demonstrations, the DQfD / DQN
driver, the leaderboard's training column."""
