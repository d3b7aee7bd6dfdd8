"""Parameter sweeps: a spec (:mod:`.spec`), its variants through the batch engine and the analysis
(:mod:`.run`), one variant as scenario files (:mod:`.export`); ``eps-sim sweep`` (:mod:`.cli`)."""
