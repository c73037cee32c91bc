"""The ``tpdrake`` command line.

Subcommands::

    tpdrake demos     SCENARIO [--count N] [--seed S] -o DEMOS.npz
    tpdrake learn     SCENARIO [--demos DEMOS.npz] [--trials N] [--seed S]
                      [--strategy NAME] [--set KEY=VALUE ...] -o MODEL.npz
    tpdrake reproduce SCENARIO --model MODEL.npz --params V [V ...] [--record OUT.html]
                      [--save-trajectory OUT.npz [--time-scale S] [--ignore-limits]]
                      [--demos DEMOS.npz] [--set KEY=VALUE ...]
    tpdrake evaluate  SCENARIO [--runs R] [--trials N] [--tests T] [--jobs J]
                      [--demos DEMOS.npz] [--seed S] [--scheduler ADDRESS] [--no-record]
                      [--strategy NAME] [--checkpoints N,N,...]
                      [--test-region demonstrated|extended] [--set KEY=VALUE ...] -o DIR
    tpdrake compare   SCENARIO --strategies A,B,... [every evaluate option but --strategy]
                      [--record] -o DIR
    tpdrake diagram   SCENARIO [--set KEY=VALUE ...] -o OUT.svg
    tpdrake init      MODEL --tip FRAME [--package NAME=DIR ...] [--start-posture Q ...]
                      [--bandwidth W] [--time-step H] [--name NAME] [--set KEY=VALUE ...]
                      -o SCENARIO.yaml

SCENARIO is a built-in name (``reaching``, ``wam``, ``push``) or a path to a YAML file.
``--set KEY=VALUE`` (repeatable) overrides a scenario field by its dotted
path (``exploration.n_trials=50``, ``task_model.n_components=auto``), checked
exactly like the same value in the YAML file; ``--strategy``,
``--checkpoints`` and ``--test-region`` are shorthands for
``exploration.strategy``, ``evaluation.checkpoints`` and
``evaluation.test_region`` (applied after the ``--set`` list).
Exit status: 0 on success; 2 with a one-line message for bad input (the
project's :class:`tpdrake.errors.UserError`; no traceback), and nothing is
written to ``-o`` then; 1 for any other exception, a bug in tpdrake: its
traceback and an ``internal error`` line on stderr.

Building the parser imports only what its help text needs (the names of the
test regions and strategies, from light modules); each command imports what
it uses inside its handler, so ``--help`` and a mistyped argument answer
before numpy's linear algebra, SciPy or Drake are loaded.
"""

from __future__ import annotations

import sys

from tpdrake.cli.arguments import check_output_paths
from tpdrake.cli.parser import build_parser
from tpdrake.errors import UserError

__all__ = ["build_parser", "main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tpdrake`` console script.

    Exit status 0 on success; 2 for the project's user errors
    (:class:`tpdrake.errors.UserError`: one line ``tpdrake CMD: error: ...``
    on stderr, no traceback); 1 for any other exception, which is a bug in
    tpdrake: its full traceback on stderr, then one ``internal error`` line;
    130 when interrupted.
    """
    args = build_parser().parse_args(argv)
    try:
        check_output_paths(args)
        return args.func(args)
    except UserError as error:
        message = " ".join(str(error).split())
        print(f"tpdrake {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tpdrake: interrupted", file=sys.stderr)
        return 130
    except Exception as error:
        # Not the user's input: a bug. The traceback goes to stderr (not to a log file):
        # it reaches the terminal, CI logs and Dask worker logs alike, and nothing is
        # left behind to clean up. The last line says what it is and what to do.
        import traceback

        traceback.print_exc(file=sys.stderr)
        summary = " ".join(f"{type(error).__name__}: {error}".split())
        print(
            f"tpdrake {args.command}: internal error (a bug in tpdrake, not in your input): "
            f"{summary}; please report it with the traceback above",
            file=sys.stderr,
        )
        return 1
