"""What the simulated humans share: value ranges (:mod:`ranges`) and the profile lookup by kind
(:mod:`profiles`). Each task's person and its named profiles live in the task's package."""
