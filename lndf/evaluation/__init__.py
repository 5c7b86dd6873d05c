"""Evaluation and data multiplication: trials of a transfer method checked in physics, in worker
processes or on Ray, resumable, summarised in the layout of Table I of the L-NDF paper; and
``generate_dataset``, which keeps the transferred episodes that succeed as a LeRobot dataset.

    summary = evaluate(EvalConfig(task="mug_rack", method="lndf", test_class="mug", trials=10, out=path))
    table, summaries = evaluate_suite(SuiteConfig(methods=("lndf",), out=path))
"""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_config": ("BackendConfig", "EvalConfig", "GenerateConfig", "SuiteConfig"),
    "_generate": ("GenerateReport", "attempt_episode", "generate_dataset"),
    "_paper": ("COLUMNS", "METHOD_LABELS", "paper_value", "render_table"),
    "_runner": ("evaluate", "evaluate_many", "evaluate_suite", "gather", "open_backend", "plot_table1", "read_records",
               "summarise", "write_report"),
    "_trial": ("TrialSpec", "TrialWorld", "run_trial", "sample_world"),
})
