"""
The argument parser of the package's commands: a usage error is one line and exit code 2.

argparse prints its usage block before a usage error; ``stickslip``, ``replay`` and ``rigctl``
print one line instead, ``<command>: error: <message>``, named by the command alone (an error
of ``stickslip sweep`` is a ``stickslip: error:``), and exit with argparse's own code 2.
``--help`` is argparse's.  Outside the layers (no ROS, nothing of the package), so that every
front end may use it.
"""

import argparse
import sys

EXIT_USAGE = 2     # a bad command line, as argparse exits


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block) and exit code 2."""

    def error(self, message):
        """Print ``<command>: error: <message>`` on stderr and exit with code 2."""
        print(f'{self.prog.split()[0]}: error: {message}', file=sys.stderr)
        sys.exit(EXIT_USAGE)
