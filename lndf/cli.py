"""The ``lndf`` command line: a thin layer over library functions.

Each area keeps its commands (tyro dataclasses with a ``run()`` method) in its own module;
this file only assembles them. Heavy imports happen inside ``run()`` so ``--help`` is fast.
"""

from __future__ import annotations

import sys
from typing import Annotated, Union

import tyro

from lndf import _cpu
from lndf.errors import LndfError
from lndf.dataset.commands import DatasetCommand
from lndf.demos.commands import DemosCommand
from lndf.evaluation.commands import Eval
from lndf.objects.commands import ObjectsCommand
from lndf.training.commands import ModelCommand, TrainCommand
from lndf.transfer.commands import Transfer
from studio.commands import StudioCommand  # the CLI is the composition root: the only lndf module that sees studio

Command = Union[
    Annotated[StudioCommand, tyro.conf.subcommand("studio", description="The demo-authoring web studio (the main job).")],
    Annotated[ObjectsCommand, tyro.conf.subcommand("objects", description="Procedural objects and mesh tools.")],
    Annotated[TrainCommand, tyro.conf.subcommand("train", description="Train an L-NDF or NDF network.")],
    Annotated[ModelCommand, tyro.conf.subcommand("model", description="Inspect and evaluate trained networks.")],
    Annotated[DemosCommand, tyro.conf.subcommand("demos", description="Oracle demos verified in simulation.")],
    Annotated[Transfer, tyro.conf.subcommand("transfer", description="Transfer a task's demos to one mesh and test it.")],
    Annotated[Eval, tyro.conf.subcommand("eval", description="Batch transfer evaluation (the paper's Table I).")],
    Annotated[DatasetCommand, tyro.conf.subcommand("dataset", description="LeRobot v3.0 datasets: export, inspect, publish.")],
]


def main(argv: list[str] | None = None) -> int:
    cmd = tyro.cli(Command, args=argv, prog="lndf", config=(tyro.conf.OmitSubcommandPrefixes,))
    try:
        _cpu.check()
        result = cmd.run()
    except LndfError as exc:
        print(f"lndf: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lndf: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
