"""Plants of the seeds' applications and their controllers.

- :mod:`~adpkit.applications.engine`, :mod:`~adpkit.applications.engine_controller`: the lean
  spark-ignition engine (Daw cyclic-dispersion model), its EGR variant and the adaptive-critic
  output-feedback controller (S0-08, S0-09).
- :mod:`~adpkit.applications.unicycle`, :mod:`~adpkit.applications.formation`: unicycle robots,
  the wedge formation and its controllers (S0-10).
- :mod:`~adpkit.applications.robot_arm`, :mod:`~adpkit.applications.nn_robot_controller`: the
  two-link arm and the Lewis-Yesildirek-Liu NN tracking controller (S1-01).

These modules use the core (systems, costs, bases, solvers, learners) and are never used by it.
"""
