"""The absl-flag scripts: train, evaluate, reproduce, benchmark and the rest.

Importing this package comes before any script module runs, so the stop
handlers of a script's first seconds live here (`stops`); so does the
config-file flag that the training scripts share.
"""

import warnings

from rat_suite.common import stops

# Only when a script runs (`python -m rat_suite.scripts.train`), not when a
# test or a user imports one: a signal handler is the process's business.
_LAUNCHED = stops.launched_script()
if _LAUNCHED is not None:
  stops.handle_signals_while_starting(_LAUNCHED)


def define_config_file(name: str, default: str, help_string: str):
  """`config_flags.DEFINE_config_file`, without its loader's warning.

  ml_collections loads `--config=file.py` with the deprecated
  `SourceFileLoader.load_module()`, and every training run printed the
  warning; only that message is silenced. Called at a script's top level,
  after its imports: importing dm_control's composer puts
  `simplefilter('always', DeprecationWarning)` in front of any filter set
  before it.
  """
  # Imported here: only the training scripts read config files.
  from ml_collections import config_flags  # pylint: disable=g-import-not-at-top

  warnings.filterwarnings(
    'ignore',
    message=r'the load_module\(\) method is deprecated',
    category=DeprecationWarning,
  )
  return config_flags.DEFINE_config_file(name, default, help_string)
