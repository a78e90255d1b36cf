"""Reusable checks for sphkit components, for the built-ins' tests and for plugin authors.

* :mod:`sphkit.testing.kernels`: property checks for a :class:`sphkit.physics.kernels.Kernel`
  (normalisation, h-scaling, compact support, monotonicity, derivative and gradient against
  finite differences of W, lattice moments) and hypothesis strategies. ``run_all_checks(MyKernel())`` runs them all.

The checks are plain functions that raise :class:`AssertionError` with a readable message and
return what they measured, so they work under pytest, unittest or a script. Hypothesis is only
needed for the strategies and is imported lazily.
"""
