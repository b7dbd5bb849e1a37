"""Export a trained policy to dependency-free C for the robot's controller.

`c_policy` turns a checkpoint (theta, the normaliser, the run's controller
settings) into a C99 pair `rat_policy.h` / `rat_policy.c` that maps the
state to the 8 servo targets with no heap and nothing beyond <math.h>.
`python -m rat_suite.scripts.export_c` is its command line.
"""

from rat_suite.export.c_policy import PRECISIONS
from rat_suite.export.c_policy import ControllerTables
from rat_suite.export.c_policy import ExportSettings
from rat_suite.export.c_policy import PolicyToExport
from rat_suite.export.c_policy import controller_tables
from rat_suite.export.c_policy import policy_from_checkpoint
from rat_suite.export.c_policy import render
from rat_suite.export.c_policy import settings_from_config
from rat_suite.export.c_policy import write_files

__all__ = (
  'PRECISIONS',
  'ControllerTables',
  'ExportSettings',
  'PolicyToExport',
  'controller_tables',
  'policy_from_checkpoint',
  'render',
  'settings_from_config',
  'write_files',
)
