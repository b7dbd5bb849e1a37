"""The fixed gaits walk: the paper's benchmark runs through the environment."""

import pytest

from rat_suite import evaluation


@pytest.mark.parametrize(
  'name, controller, controller_config',
  [
    ('pure_bezier', 'bezier', {}),
    ('zero', 'bezier', {}),  # 'authors' convention: zero is the template.
    ('pure_bezier', 'bezier', {'convention': 'table_ii'}),
    ('zero', 'rahme', {}),  # Hyun's curve with zero residuals.
  ],
)
def test_template_gaits_walk_about_a_metre_straight_on_flat(
  name, controller, controller_config
):
  policy = evaluation.fixed_policy(name, controller, controller_config)
  (episode,) = evaluation.evaluate(policy, 'flat')  # 5000 steps = 10 s.
  assert episode.steps == 5000
  assert not episode.fell
  # 0.945 m with NeRmo's servo (the default), 1.234 m with the ideal one.
  assert episode.advance_distance >= 0.9
  assert episode.max_lateral_offset < episode.advance_distance / 4


def test_pure_bezier_needs_the_bezier_controller():
  with pytest.raises(ValueError, match='bezier'):
    evaluation.fixed_policy('pure_bezier', 'joint')
  with pytest.raises(ValueError, match='Unknown fixed policy'):
    evaluation.fixed_policy('dance')
