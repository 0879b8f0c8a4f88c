"""experiments: the paper's experiments (docs/model.md §6), measured against baselines.

One module per experiment (``task_modification``, ``loop_filtering``, ``multi_level``,
``speedup``, ``robustness``), each with ``run(ctx) -> ExperimentResult``; peer methods in
``baselines``; :func:`varauto.experiments.runner.reproduce` runs them and writes report.md,
the figures and results.json (``varauto reproduce``; docs/experiments.md).
"""
