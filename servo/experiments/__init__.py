"""Simulated grasp trials and their reports: trial configuration and results, the trial runner, the
grasp judgement, the results store, the executors (local processes or Dask), reports and comparisons.
"""
