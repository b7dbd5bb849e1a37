"""The absl-flag scripts: train, evaluate, reproduce, benchmark and the rest.

Importing this package comes before any script module runs, so the stop
handlers of a script's first seconds live here (`stops`); so does the
config-file flag that the training scripts share.
"""

from collections.abc import Iterator
import contextlib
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


CONFIG_PREFIX = '--config.'


def parse_flags(argv: list[str]) -> list[str]:
  """absl's flag parsing (`app.parse_flags_with_usage`), for
  `app.run(main, flags_parser=parse_flags)` in a script with a `--config`
  file flag.

  A bad flag stops the script as absl's parser does, with one line
  ('FATAL Flags parsing error: ...', exit status 1). An override of a field
  the config lacks (`--config.num_epochs=1`, where the field is
  `ars.num_epochs`) makes ml_collections raise a bare AttributeError from
  inside absl, forty lines of traceback; here it is the same one line,
  naming the override and the fields there are.
  """
  import sys  # pylint: disable=g-import-not-at-top

  from absl import app  # pylint: disable=g-import-not-at-top

  try:
    return app.parse_flags_with_usage(argv)
  except (AttributeError, KeyError):
    found = _unknown_override(argv)
    if found is None:
      raise
  sys.stderr.write(
    f'FATAL Flags parsing error: {found}\n'
    'Pass --helpshort or --helpfull to see help on flags.\n'
  )
  raise SystemExit(1)


def _unknown_override(argv: list[str]) -> str | None:
  """Which `--config.` override of `argv` names no field of the config
  file's config, with the fields at that level; None when none does (or
  the config file cannot be read here: ml_collections' error stands)."""
  import importlib.util  # pylint: disable=g-import-not-at-top

  files = [
    arg.split('=', 1)[1] if arg.startswith('--config=') else argv[k + 1]
    for k, arg in enumerate(argv)
    if arg.startswith('--config=') or (arg == '--config' and k + 1 < len(argv))
  ]
  if not files:
    return None
  path, _, argument = files[-1].partition(':')
  try:
    spec = importlib.util.spec_from_file_location('_rat_suite_config', path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    config = module.get_config(argument) if argument else module.get_config()
  except Exception:  # pylint: disable=broad-except
    return None
  for arg in argv[1:]:
    if not arg.startswith(CONFIG_PREFIX):
      continue
    node, where = config, list[str]()
    for part in arg[len(CONFIG_PREFIX) :].split('=')[0].split('.'):
      if not hasattr(node, 'keys') or part not in node:
        at = f'config.{".".join(where)}' if where else 'the config'
        fields = sorted(node.keys()) if hasattr(node, 'keys') else []
        listed = f'; its fields: {", ".join(fields)}' if fields else ''
        return f'{arg}: {at} has no field {part!r}{listed}.'
      node, where = node[part], where + [part]
  return None


@contextlib.contextmanager
def usage_errors() -> Iterator[None]:
  """Bad input found before any work (no checkpoint at the path, a setting
  the code refuses) as absl's usage error: the usage and one line naming
  it, exit status 1, no traceback. Wrap only the reading of input: a
  ValueError later is a bug and keeps its traceback."""
  from absl import app  # pylint: disable=g-import-not-at-top

  try:
    yield
  except FileNotFoundError as error:
    raise app.UsageError(error.strerror or str(error)) from None
  except ValueError as error:
    raise app.UsageError(str(error)) from None
