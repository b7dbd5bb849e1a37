"""Where the model files are, in a source checkout and in an installed copy.

The MJCF lives in the repository's top-level `third_party_assets/` (one folder
per origin, each with a README). setup.cfg installs that folder as the package
`rat_suite.third_party_assets`, so both layouts resolve here.
"""

import pathlib

_SOURCE_TREE_ASSETS = (
  pathlib.Path(__file__).resolve().parent.parent / 'third_party_assets'
)


def assets_dir() -> pathlib.Path:
  """The folder that holds `rat/rat.xml` and any other model files."""
  try:
    # Only an installed copy has it (setup.cfg's package data).
    from rat_suite import third_party_assets  # pylint: disable=g-import-not-at-top
  except ImportError:
    return _SOURCE_TREE_ASSETS
  return pathlib.Path(third_party_assets.__file__).resolve().parent


def rat_xml_path() -> pathlib.Path:
  """The rat's MJCF file; raises FileNotFoundError naming where it looked."""
  path = assets_dir() / 'rat' / 'rat.xml'
  if not path.is_file():
    raise FileNotFoundError(
      f'The rat model is missing: expected {path}. Reinstall rat_suite '
      '(pip install .) or run from a complete source checkout.'
    )
  return path
