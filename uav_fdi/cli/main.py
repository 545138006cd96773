"""The ``uav-fdi`` command line.

Each sub-command is one module of :mod:`uav_fdi.cli` with a ``register(sub)``;
this module only wires them and turns boundary errors into a one-line message and exit code 2.

Example
-------
>>> main(["trim", "--backend", "builtin", "--airspeed-mps", "-3", "--altitude-m", "100"])
2
"""

from __future__ import annotations

from uav_fdi.threads import limit_blas_threads

limit_blas_threads()  # before numpy loads

import argparse  # noqa: E402 - after the thread limit
import sys
import warnings

from uav_fdi import __version__
from uav_fdi.cli import (aircraft, alfa, calibrate, campaign, check, demo, design, fly,  # noqa: E402
                         monitor, reproduce, trim)
from uav_fdi.errors import UserInputError

__all__ = ["main", "build_parser", "SUBCOMMANDS"]

#: One module per sub-command, in the order ``uav-fdi --help`` lists them; each has ``register(sub)``.
SUBCOMMANDS = (trim, aircraft, check, fly, design, calibrate, demo, monitor, campaign, alfa, reproduce)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2, no traceback
        self.print_usage(sys.stderr)
        raise UserInputError(message)

    def _get_values(self, action, arg_strings):
        # argparse drops a "--" given as an option's value (`--workers=--`) and passes an empty list on
        # instead of the number: refuse it here (found by tests/test_fuzz_inputs.py)
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected a value, got '--'")
        return super()._get_values(action, arg_strings)


def build_parser() -> argparse.ArgumentParser:
    """The ``uav-fdi`` argument parser with every sub-command of :data:`SUBCOMMANDS` registered."""
    parser = _Parser(prog="uav-fdi", description="Actuator fault detection, isolation and estimation for fixed-wing UAVs.")
    parser.add_argument("--version", action="version", version=f"uav-fdi {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    for module in SUBCOMMANDS:
        module.register(sub)
    return parser


def main(argv=None) -> int:
    """Run ``uav-fdi`` with ``argv`` (default ``sys.argv[1:]``); the exit code (2: bad input, one ``error:`` line).

    Parameters
    ----------
    argv : list of str or None, optional
        The command line after the program name; None (default):
        ``sys.argv[1:]``.

    Returns
    -------
    int
        The sub-command's exit code; 2 on bad input, 130 on Ctrl-C.
    """
    parser = build_parser()
    # Python warnings (numerical, library) are held until the command ends: on bad input only the one
    # `error:` line is printed, not warnings that merely follow from the bad value
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            args = parser.parse_args(argv)
            rc = int(args.func(args) or 0)
        except UserInputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:  # e.g. `uav-fdi trim ... | head`
            sys.stderr.close()
            return 0
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return rc


if __name__ == "__main__":
    sys.exit(main())
