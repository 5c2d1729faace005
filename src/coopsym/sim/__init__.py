"""Simulation: the compiled loop that runs a controller on the closed-chain plant (:mod:`.engine`) and the
results it returns (:mod:`.results`: named signals, summary, open-format files)."""
