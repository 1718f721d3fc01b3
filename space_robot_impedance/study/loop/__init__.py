"""The closed loop in one process and its verdict: the run (:mod:`.closed_loop`), the
stability report of its sampled loop (:mod:`.stability`), the verdict's criteria
(:mod:`.verdict`) and the envelope of one-factor variations (:mod:`.envelope`)."""
