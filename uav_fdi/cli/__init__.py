"""The ``uav-fdi`` command line: one module per sub-command, wired by :mod:`uav_fdi.cli.main`.

The top layer of the package: these modules parse and check the user's
options, call the library below and print; nothing else imports them.
"""

from uav_fdi.cli.main import build_parser, main

__all__ = ["main", "build_parser"]
