"""The absl-flag scripts: train, evaluate, reproduce, benchmark and the rest.

Importing this package comes before any script module runs, so the one
warning filter the scripts share lives here.
"""

import warnings

# ml_collections' config_flags loads `--config=file.py` with the deprecated
# `SourceFileLoader.load_module()`; every training run printed the warning.
# Only that message is silenced.
warnings.filterwarnings(
  'ignore',
  message=r'the load_module\(\) method is deprecated',
  category=DeprecationWarning,
)
