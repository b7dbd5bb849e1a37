"""The rat_suite tasks: walking forward (Eq. 6-7 of the paper)."""

from rat_suite.tasks.locomotion import Locomotion
from rat_suite.tasks.locomotion import flat_state
from rat_suite.tasks.rewards import RewardConfig
