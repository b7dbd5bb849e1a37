"""Fixed policies and the pure Bezier gait."""

import dm_env
import numpy as np
import pytest

from rat_suite.control import fixed_policies
from rat_suite.control import generators
from rat_suite.control import interfaces

_TIME_STEP = dm_env.restart(observation={'x': np.zeros(3)})


def test_zero_action_policy():
  spec = interfaces.make_action_spec(12)
  policy = fixed_policies.ZeroActionPolicy(spec)
  action = policy(_TIME_STEP)
  np.testing.assert_array_equal(action, np.zeros(12))
  spec.validate(action)
  action[0] = 5.0  # The caller's copy; the policy is unchanged.
  np.testing.assert_array_equal(policy(_TIME_STEP), np.zeros(12))


def test_constant_policy_checks_its_action():
  spec = interfaces.make_action_spec(8)
  with pytest.raises(ValueError, match='shape'):
    fixed_policies.ConstantActionPolicy(spec, np.zeros(12))
  with pytest.raises(ValueError, match='within'):
    fixed_policies.ConstantActionPolicy(spec, np.full(8, 1.5))


@pytest.mark.parametrize('convention', generators.CONVENTIONS)
def test_pure_bezier_is_the_template_in_both_conventions(convention):
  action = fixed_policies.pure_bezier_action(convention)
  mapping = generators.parameter_map(convention, 0.03)
  np.testing.assert_allclose(
    generators.action_to_parameters(action, mapping),
    generators.template_parameters(0.03),
    atol=1e-15,
  )
  policy = fixed_policies.pure_bezier_policy(
    interfaces.make_action_spec(12), convention
  )
  np.testing.assert_array_equal(policy(_TIME_STEP), action)


def test_pure_bezier_is_the_zero_action_under_the_authors_convention():
  np.testing.assert_array_equal(
    fixed_policies.pure_bezier_action('authors'), np.zeros(12)
  )
  np.testing.assert_array_equal(
    fixed_policies.pure_bezier_action('table_ii'),
    [-1, -1, -1, 0, 1, 1, 1, 1, 1, 1, 1, -1],
  )


def test_pure_bezier_needs_the_12d_interface():
  with pytest.raises(ValueError, match='12-D'):
    fixed_policies.pure_bezier_policy(interfaces.make_action_spec(10))
