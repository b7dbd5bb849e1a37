"""The twin fingerprint against the committed one: a fresh build of the
golden run's environment has the fingerprint the golden file records, so
any change to what is hashed, or how (the MJCF's 17 digits, the hash's
prefix), is seen without training."""

import numpy as np
from test_golden_run import GOLDEN
from test_golden_run import golden_config

from rat_suite import training
from rat_suite import twin


def test_a_fresh_build_has_the_committed_fingerprint():
  hooks = training.make_hooks(golden_config('flat'), batch_size=1)
  env = hooks.make_env()
  try:
    fingerprint = hooks.fingerprint(env)
  finally:
    env.close()
  with np.load(GOLDEN) as golden:
    assert fingerprint == str(golden['twin_fingerprint'])
  assert fingerprint.startswith('twin-') and len(fingerprint) == 21
  assert twin.fingerprint(env.task) == fingerprint
