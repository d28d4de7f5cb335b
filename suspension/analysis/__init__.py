"""Mechanism analysis: what the five-bar itself allows, whatever the controller.

* :mod:`~suspension.analysis.floor`: the quasi-static floor on peak pitch over a
  step, for the shipped mechanism or a changed one, and the least link range a
  target floor needs;
* :mod:`~suspension.analysis.floor_lifted`: the floor when one wheel per side
  may lift (static stability with a margin);
* :mod:`~suspension.analysis.floor_phases`: the floor phase by phase of a
  climb, against an episode's trace;
* :mod:`~suspension.analysis.floor_plots`: their figures;
* :mod:`~suspension.analysis.world_floor`: the floor on peak pitch and roll over
  any terrain, from its map alone (every episode's own world's floor);
* :mod:`~suspension.analysis.floor_check`: a recorded trace against that floor.

It reads the mechanism (:mod:`suspension.sim`) and nothing above it, so the
controllers and the evaluation can both use it; ``suspension-eval floor`` prints it.
"""
