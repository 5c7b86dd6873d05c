"""The ``lndf`` command line: a thin layer over library functions, and with the studio one of
the two composition roots (the only places that see every layer).

Each area keeps its commands (tyro dataclasses with a ``run()`` method, most of them wrapping the
library's own config dataclasses) in a module here. A command imports the library inside its
``run()``, so ``lndf --help`` and a wrong invocation cost only these light modules.
"""

from __future__ import annotations

import os
import sys
from typing import Annotated, Union

import tyro

from lndf import _cpu
from lndf.cli._dataset import DatasetCommand
from lndf.cli._demos import DemosCommand
from lndf.cli._evaluation import EvalCommand
from lndf.cli._objects import ObjectsCommand
from lndf.cli._training import ModelCommand, TrainPreset
from lndf.cli._transfer import Transfer
from lndf.errors import LndfError
from studio.config import StudioConfig

__all__ = ["Command", "main"]

Command = Union[
    Annotated[StudioConfig, tyro.conf.subcommand("studio", description="The demo-authoring web studio (the main job).")],
    Annotated[ObjectsCommand, tyro.conf.subcommand("objects", description="Procedural objects and mesh tools.")],
    Annotated[TrainPreset, tyro.conf.subcommand("train", description="Train an L-NDF, NDF or E-L-NDF network.")],
    Annotated[ModelCommand, tyro.conf.subcommand("model", description="Inspect and evaluate trained networks.")],
    Annotated[DemosCommand, tyro.conf.subcommand("demos", description="Oracle demos verified in simulation.")],
    Annotated[Transfer, tyro.conf.subcommand("transfer", description="Transfer a task's demos to one mesh and test it.")],
    Annotated[EvalCommand, tyro.conf.subcommand("eval", description="Batch transfer evaluation (the paper's Table I).")],
    Annotated[DatasetCommand, tyro.conf.subcommand("dataset", description="LeRobot v3.0 datasets: export, inspect, publish.")],
]


def _run(cmd) -> int:
    if isinstance(cmd, StudioConfig):
        cmd.validate()  # before the app (and a server) loads
        # lazy: the app loads viser, MuJoCo and the networks; `lndf --help` must not
        from studio.app import serve_forever

        return serve_forever(cmd)
    return int(cmd.run() or 0)


def _quiet_stdout() -> None:
    """The reader of stdout went away (``lndf ... | head``): send what is left to /dev/null, so
    neither the rest of the output nor the interpreter's final flush raises again."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def main(argv: list[str] | None = None) -> int:
    try:
        cmd = tyro.cli(Command, args=argv, prog="lndf", config=(tyro.conf.OmitSubcommandPrefixes,))
    except BrokenPipeError:  # --help piped into `head`
        _quiet_stdout()
        return 0
    try:
        _cpu.check()
        return _run(cmd)
    except LndfError as exc:
        print(f"lndf: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lndf: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        _quiet_stdout()
        return 0


if __name__ == "__main__":
    sys.exit(main())
