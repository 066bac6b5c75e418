"""What the tasks' environments share: action, option and render checks and the human's random
streams (:mod:`common`), gymnasium-robotics' Fetch model (:mod:`fetch`). Each env is in its task's package."""
