"""The rat_suite walkers: the NeRmo-like rat."""

from rat_suite.walkers.rat import Rat
from rat_suite.walkers.rat import RatObservables
