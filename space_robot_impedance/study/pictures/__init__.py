"""Pictures, computed from runs and never simulating: the paper's figures
(:mod:`.figures`), the capture's animation (:mod:`.animation`), a sweep's maps
(:mod:`.sweep_plots`)."""
