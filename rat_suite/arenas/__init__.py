"""The rat_suite arenas: the flat floor, the paper's obstacle scenes and the
random terrain of the paper's environment randomisation."""

from rat_suite.arenas.floors import Flat
from rat_suite.arenas.floors import RatArena
from rat_suite.arenas.random_prisms import PrismConfig
from rat_suite.arenas.random_prisms import PrismLayout
from rat_suite.arenas.random_prisms import RandomPrisms
from rat_suite.arenas.random_prisms import flat_layout
from rat_suite.arenas.random_prisms import prism_layout
from rat_suite.arenas.scenes import Hills
from rat_suite.arenas.scenes import Logs
from rat_suite.arenas.scenes import Planks
