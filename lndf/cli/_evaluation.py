"""``lndf eval column`` and ``lndf eval suite``: batch transfer evaluation, one column or the whole
of the paper's Table I. The options are ``lndf.evaluation``'s own configs."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Annotated, Union

import tyro

from lndf.evaluation import BackendConfig, EvalConfig, SuiteConfig

Flat = tyro.conf.OmitArgPrefixes


@dataclass
class Column:
    """Transfer a task's demos to unseen objects (a class, or a folder of your meshes) and check
    each result in physics: one column of Table I. Prints the summary as JSON."""

    config: Annotated[EvalConfig, Flat]
    run_on: Annotated[BackendConfig, Flat] = field(default_factory=BackendConfig)

    def run(self) -> int:
        self.config.validate()  # before the library loads and a cluster starts
        self.run_on.validate()
        # lazy: the runner loads the simulator and the networks; `lndf --help` must not
        from lndf.evaluation import evaluate, open_backend

        with open_backend(self.run_on.backend, self.run_on.address) as backend:
            summary = evaluate(self.config, backend=backend)
        print(json.dumps(summary))
        return 0


@dataclass
class Suite:
    """The paper's whole Table I: every column for each method and pose kind, trials round-robin
    over the columns through one pool (or Ray). Prints the table."""

    config: Annotated[SuiteConfig, Flat]
    run_on: Annotated[BackendConfig, Flat] = field(default_factory=BackendConfig)

    def run(self) -> int:
        self.config.validate()  # before the library loads and a cluster starts
        self.run_on.validate()
        # lazy: the runner loads the simulator and the networks; `lndf --help` must not
        from lndf.evaluation import evaluate_suite, open_backend

        if self.config.report_only:
            table, _ = evaluate_suite(self.config)
        else:
            with open_backend(self.run_on.backend, self.run_on.address) as backend:
                table, _ = evaluate_suite(self.config, backend=backend)
        print(table)
        return 0


EvalCommand = Union[
    Annotated[Column, tyro.conf.subcommand("column", description="One column of Table I (a task, a method, "
                                                                   "a test class or your meshes, a pose kind).")],
    Annotated[Suite, tyro.conf.subcommand("suite", description="The paper's whole Table I, resumable.")],
]
