"""Evaluation of the scripted pipeline: episodes measured against ground truth, plots, the CLI.

``python -m evaluation.evaluate`` runs episodes (``evaluation.episode.run_episode``) and writes
their metrics, plots and videos (``evaluation.video``). It sits above ``baseline`` and ``envs``;
``benchmarks`` builds on it.
"""
