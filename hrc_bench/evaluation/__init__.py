"""Evaluation: running a policy under a task card's protocol (:mod:`protocol`), every derived seed
and random-stream salt (:mod:`seeding`), the normalization anchors (:mod:`anchors`), the scores and
their confidence intervals (:mod:`scoring`), the built-in policies (:mod:`policies`), physics-share
measurement (:mod:`speed`)."""
