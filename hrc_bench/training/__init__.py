"""Training support: the arguments every baseline script shares (:mod:`arguments`), hyperparameter
files (:mod:`hyperparams`), checkpoints (:mod:`checkpoints`), run folders' time and resume records
(:mod:`run_log`), what Minari datasets share (:mod:`datasets`), jobs on Ray (:mod:`engine`) and
grids of them (:mod:`sweep`). Each task's driver is in its package."""
