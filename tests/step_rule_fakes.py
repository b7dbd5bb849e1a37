"""A step rule's settings over a fake simulation, for the step-rule tests."""

import numpy as np

from rat_suite.control import interfaces
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import outcome
from rat_suite.tasks import rewards
from rat_suite.tasks import step_rule
from rat_suite.walkers import rat_constants


def rule_settings(
  rule=falls.DEFAULT_RULE,
  goal=(1.0, 0.0),
  max_ground=0.0,
  episode_steps=5000,
  action_filter=0.0,
  hold_steps=1,
  max_latency_steps=0,
  controller='joint',
  controller_config=None,
  noisy=False,
):
  """A step rule's settings over a fake simulation whose sensordata is the
  reading itself and whose ctrl columns are the 8 servos; geoms 1 and 3 are
  the rat's trunk and head. Eq. 7's default weights at 2 ms a step."""
  mask = np.zeros(5, dtype=bool)
  mask[[1, 3]] = True
  return step_rule.RuleSettings(
    controller=interfaces.make_interface(
      controller, controller_config, geometry=rat_constants.LEG_GEOMETRY
    ),
    index=layout.SensorIndex(
      actuator_ids=np.arange(8),
      reading=np.arange(layout.READING_SIZE),
      body_geom_mask=mask,
    ),
    control_timestep=0.002,
    episode_steps=episode_steps,
    terminate_on_fall=True,
    numbers=outcome.outcome_numbers(
      np.array(goal), rewards.RewardConfig(), rule, 0.002, max_ground
    ),
    body_contact=rule.body_contact,
    action_filter=action_filter,
    hold_steps=hold_steps,
    max_latency_steps=max_latency_steps,
    standing=np.full(8, -1.0),
    noisy=noisy,
  )
