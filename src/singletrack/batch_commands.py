"""The old name of :mod:`singletrack.batch.commands` (the ``sweep`` command), kept so that
code importing it goes on working: this module *is* that one."""

import sys

from .batch import commands

sys.modules[__name__] = commands
