"""The closed loop (``vinedesign grow``): plan, grow, measure the tip, learn the turn model, replan.

* :mod:`vinedesign.loop.board`: the board driven one live job at a time (a real or simulated
  board over its link, or an in-process model of its feed arithmetic for Monte Carlo runs);
* :mod:`vinedesign.loop.measure`: the tip pose from a camera through the tracker, typed by
  the user, or predicted when nothing is seen;
* :mod:`vinedesign.loop.world`: the simulated table that owns the truth (the body the board's
  log grows with true turn errors, contact with obstacles, camera frames);
* :mod:`vinedesign.loop.grow`: the loop itself and its run log; :mod:`vinedesign.loop.plot`:
  planned versus tracked versus true body.

docs/closed-loop.md describes the loop, its model and its figures.
"""
