"""The claims the campaign's runs test: a catalogue of comparisons.

A `Claim` compares two `Side`s (a method trained on a task, tested on a
scene) by one measure; `needs` says which test episodes its sides read,
and `claim_rows` judges each claim by the Welch rule of `verdicts`, a pure
function of the `scores.Scores` (the campaign report measures them). Three
catalogues: `CLAIMS`, the paper's (each with where the paper says it and
its numbers); `PROBE_CLAIMS`, the logs probe's (a question about the twin);
`BEYOND_CLAIMS`, the cells beyond the paper (a terrain curriculum, the
paper's own actuators). The crossing measures of the 3 cm logs are defined
here too: a crossing counts only on course.
"""

from collections.abc import Sequence
import dataclasses
import functools
from typing import Any

import numpy as np

from rat_suite.arenas import scenes
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import paper
from rat_suite.experiments import paper_numbers
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import scores as scores_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import verdicts
from rat_suite.walkers import rat_constants

SCENES = protocol_lib.SCENES
RANDOM = protocol_lib.RANDOM


# ---------------------------------------------------------- the claims --
@dataclasses.dataclass(frozen=True)
class Side:
  """One side of a claim: a method trained on a task, tested on a scene
  (`trained_on` None for a method with nothing to train: the pure Bezier
  gait, one fixed policy)."""

  method: str
  trained_on: str | None
  tested_on: str

  @property
  def fixed(self) -> bool:
    return self.trained_on is None

  def describe(self) -> str:
    label = methods_lib.get(self.method).label
    if self.fixed:
      return f'{label} (untrained, on {self.tested_on})'
    return f'{label} ({self.trained_on} -> {self.tested_on})'


@dataclasses.dataclass(frozen=True)
class Claim:
  """A claim of the paper that two sides of the campaign's runs test.

  Attributes:
    group: The claim, as the report groups it.
    measure: The measure compared (a key of `statistics.outcome`).
    ours: The side the paper says is better.
    theirs: The other side.
    higher_is_better: False for the stability measures.
    paper: The paper's values for (ours, theirs), as printed (None where
      it prints none).
    source: Where in the paper.
  """

  group: str
  measure: str
  ours: Side
  theirs: Side
  higher_is_better: bool = True
  paper: tuple[float | str | None, float | str | None] = (None, None)
  source: str = ''


RAHME_RANDOM = 'ours ahead of Rahme et al. on random terrain'
RAHME_FLAT = 'ours ahead of Rahme et al. on flat'
RAHME_OBSTACLES = 'ours ahead of Rahme et al. over obstacles'
PPO = 'ours ahead of PPO'
TRANSFER = 'randomisation transfers'
IN_SCENE = 'a policy does best on the scene it was trained on'
BEZIER = 'ours ahead of the pure Bezier benchmark'
BEZIER_BENCHMARK_SCENE = 'flat'
"""Where the pure Bezier benchmark is measured. The paper: "we take the
advance distance of the pure Bezier trajectory in the flat scenario as a
benchmark ... our method outperforms this benchmark in all scenarios"
(docs/readings.md); its Fig. 5 draws the gait's advance on each scene as
well, a lower bar on the obstacle scenes."""
STABILITY = 'stability: ours steadier than Rahme et al. on flat'
FIG5 = 'Fig. 5: ours ahead of every method in every scene'
FIG5_BASELINES = ('rahme', 'ars_end', 'ars_pos', 'ppo_end', 'ppo_pos')
"""The methods Fig. 5 sets against ours on each scene."""


T4, T5, T6 = paper_numbers.TABLE4, paper_numbers.TABLE5, paper_numbers.TABLE6


def _table5_claim(group: str, scene: str) -> Claim:
  """Ours against Rahme et al., both trained on 'random', by Table V's
  max advance on `scene`."""
  return Claim(
    group,
    'max_advance',
    Side('ours', RANDOM, scene),
    Side('rahme', RANDOM, scene),
    paper=(T5[scene]['ours'][0], T5[scene]['rahme'][0]),
    source='Table V',
  )


CLAIMS = (
  _table5_claim(RAHME_RANDOM, RANDOM),
  _table5_claim(RAHME_FLAT, 'flat'),
  # Table V's obstacle scenes where the paper has ours ahead (on logs it
  # has Rahme et al. ahead: 0.844 against 0.732 m), and its Rahme et al.
  # "fall down" on the hills: the share of test episodes that fell.
  *(_table5_claim(RAHME_OBSTACLES, s) for s in ('planks', 'hills')),
  Claim(
    RAHME_OBSTACLES,
    'fell',
    Side('ours', RANDOM, 'hills'),
    Side('rahme', RANDOM, 'hills'),
    higher_is_better=False,
    paper=(None, T5['hills']['rahme'][0]),
    source='Table V',
  ),
  # The paper's Table IV: a policy trained on flat falls or strays on the
  # obstacle scenes; Table V: ours trained on 'random' crosses them all.
  *(
    Claim(
      TRANSFER,
      'advance_distance',
      Side('ours', RANDOM, scene),
      Side('ours', 'flat', scene),
      paper=(None, T4['flat'][scene]),
      source='Tables IV and V',
    )
    for scene in ('planks', 'hills', 'logs')
  ),
  *(
    Claim(
      STABILITY,
      measure,
      Side('ours', trained, 'flat'),
      Side('rahme', trained, 'flat'),
      higher_is_better=False,
      paper=(T6[trained]['ours'][k], T6[trained]['rahme'][k]),
      source='Table VI',
    )
    for trained in paper.TABLE6_TRAINED_ON
    for k, measure in enumerate(paper_numbers.TABLE6_MEASURES)
  ),
  # Table IV: "the strategy learned in one scenario is challenging to
  # transfer to other scenarios": on each scene, the policy trained there
  # ahead of each trained elsewhere (every column's diagonal is its best).
  *(
    Claim(
      IN_SCENE,
      'advance_distance',
      Side('ours', tested, tested),
      Side('ours', trained, tested),
      paper=(T4[tested][tested], T4[trained][tested]),
      source='Table IV',
    )
    for tested in SCENES
    for trained in SCENES
    if trained != tested
  ),
  # Fig. 5's text: ours, trained and tested on each scene, beyond the pure
  # Bezier gait's advance on flat.
  *(
    Claim(
      BEZIER,
      'advance_distance',
      Side('ours', scene, scene),
      Side(paper.BASELINE, None, BEZIER_BENCHMARK_SCENE),
      source='Fig. 5 and its text',
    )
    for scene in SCENES
  ),
  # Fig. 5: "our method outperforms ... in all scenarios": ours against
  # each baseline trained and tested on each scene, by the final advance of
  # each run's policy (ARS: the validation-best; PPO: the last).
  *(
    Claim(
      FIG5,
      'advance_distance',
      Side('ours', scene, scene),
      Side(baseline, scene, scene),
      paper=(T4[scene][scene], None),
      source='Fig. 5',
    )
    for scene in SCENES
    for baseline in FIG5_BASELINES
  ),
  # PPO on 'random' (not a panel of Fig. 5; the flat ones are above).
  *(
    Claim(
      PPO,
      'advance_distance',
      Side('ours', RANDOM, RANDOM),
      Side(ppo, RANDOM, RANDOM),
      source='Fig. 5 (curves only)',
    )
    for ppo in ('ppo_end', 'ppo_pos')
  ),
)
"""Every claim of the paper the campaign's cells test, in the order of the
cells: one entry a claim, or a family of claims over scenes or baselines."""


def _past_tall_log_m(which: int) -> float:
  """How far the torso advances on logs before all four feet are past the
  tall (3 cm) log `which` (0: the first, -1: the last): where its bump
  meets the floor again plus how far the hind feet stand behind the torso
  in the neutral pose (0.060 m). From the scene and the rat as built."""
  logs = scenes.Logs()
  tall = np.flatnonzero(logs.proud_heights == logs.proud_heights.max())
  hind_feet_behind = -min(
    hip[0] + foot[0]
    for hip, foot in zip(
      rat_constants.HIP_POSITIONS, rat_constants.NEUTRAL_FOOT_POSITION
    )
  )
  start_x = logs.start_position[0]
  return float(logs.bump_ends[tall[which]] + hind_feet_behind - start_x)


@functools.cache
def logs_cleared_m() -> float:
  """All four feet past the first 3 cm log: its bump ends 0.821 m ahead of
  the start (axis 0.75 m, radius 0.1 m, 3 cm proud), plus 0.060 m: 0.88 m
  (docs/results.md, "The 3 cm logs")."""
  return _past_tall_log_m(0)


@functools.cache
def all_logs_cleared_m() -> float:
  """All four feet past the last 3 cm log (axis 1.2 m): 1.33 m."""
  return _past_tall_log_m(-1)


def on_course(episode: dict[str, Any]) -> bool:
  """A test episode that neither fell nor deviated (`metrics`): only such
  an episode's advance counts as a crossing."""
  return not episode['fell'] and not episode['deviated']


PAST_FIRST_3CM_LOG = 'past_first_3cm_log'
"""A test episode's 1 when it is `on_course` and its max advance reaches
`logs_cleared_m()`, else 0: its seed mean is the share of episodes that
crossed the first 3 cm log on course."""
PAST_ALL_3CM_LOGS = 'past_all_3cm_logs'
"""The same past all four 3 cm logs (`all_logs_cleared_m()`)."""
CROSSING_DISTANCES = {
  PAST_FIRST_3CM_LOG: logs_cleared_m,
  PAST_ALL_3CM_LOGS: all_logs_cleared_m,
}
PROBE_LOGS = 'what crossing the 3 cm logs takes'


PROBE_CLAIMS = tuple(
  Claim(
    PROBE_LOGS,
    measure,
    Side('ours_ideal_servo', 'logs', 'logs'),
    Side('ours', 'logs', 'logs'),
    source="campaign cell 'logs_probe'",
  )
  for measure in ('max_advance', PAST_FIRST_3CM_LOG, PAST_ALL_3CM_LOGS)
)
"""The logs probe: ours trained on logs on the ideal servo against ours on
NeRmo's, by how far they get and how often they cross. Questions about the
twin, not claims of the paper, so never counted among the paper's
verdicts."""

CURRICULUM_LOGS = 'a terrain curriculum climbs the 3 cm logs'
CURRICULUM_METHODS = (
  ('ours_curriculum', 'curriculum'),
  ('ours_curriculum_k35', 'curriculum_levers'),
  ('ours_curriculum_hold', 'curriculum_levers'),
  ('ours_curriculum_fine', 'curriculum_levers'),
)
"""The curriculum methods (and their cells) the report sets against ours."""
CURRICULUM_GENERAL = 'the curriculum generalist walks as ours on random'
AUTHORS_SERVO = "the paper's own actuators walk farther"


BEYOND_CLAIMS = (
  *(
    Claim(
      CURRICULUM_LOGS,
      measure,
      Side(method, 'logs', 'logs'),
      Side('ours', 'logs', 'logs'),
      source=f"campaign cell '{cell}'",
    )
    for method, cell in CURRICULUM_METHODS
    for measure in ('advance_distance', 'max_advance', PAST_ALL_3CM_LOGS)
  ),
  Claim(
    CURRICULUM_LOGS,
    'advance_distance',
    Side('ours_curriculum', 'logs', 'logs'),
    Side(paper.BASELINE, None, BEZIER_BENCHMARK_SCENE),
    source="campaign cell 'curriculum'; the paper's benchmark",
  ),
  # Table V's measure on every scene: the generalist should not lose what
  # ours trained on random walks (the issue: within its seed spread).
  *(
    Claim(
      CURRICULUM_GENERAL,
      'max_advance',
      Side('ours_curriculum', RANDOM, scene),
      Side('ours', RANDOM, scene),
      source="campaign cell 'curriculum'",
    )
    for scene in (RANDOM, *SCENES)
  ),
  *(
    Claim(
      AUTHORS_SERVO,
      'advance_distance',
      Side('ours_authors_servo', scene, scene),
      Side('ours', scene, scene),
      paper=(T4[scene][scene], None),
      source="campaign cell 'authors_servo'; Table IV's diagonal",
    )
    for scene in ('logs', 'flat')
  ),
  Claim(
    AUTHORS_SERVO,
    PAST_ALL_3CM_LOGS,
    Side('ours_authors_servo', 'logs', 'logs'),
    Side('ours', 'logs', 'logs'),
    source="campaign cell 'authors_servo'",
  ),
)
"""Beyond the paper (issue 33): ours with a terrain curriculum on NeRmo's
servo, and ours on the paper's own actuators, each against ours as the
campaign trained it. Never counted among the paper's verdicts."""


# ------------------------------------------------------------ derive --
def sources(
  side: Side, scores: scores_lib.Scores
) -> Sequence[scores_lib.Source]:
  """The runs of `side` that `scores` holds (its finished seeds), or its
  fixed policy."""
  if side.trained_on is None:
    return [scores_lib.Fixed(side.method)]
  return scores.specs(side.method, side.trained_on)


def needs(
  claims: Sequence[Claim], scores: scores_lib.Scores
) -> list[scores_lib.Need]:
  """The test episodes that judging `claims` on `scores` reads."""
  return [
    scores_lib.Need(source, side.tested_on)
    for claim in claims
    for side in (claim.ours, claim.theirs)
    for source in sources(side, scores)
  ]


def crossed(episode: dict[str, Any], measure: str) -> bool:
  """Whether a test episode crossed as the crossing measure `measure`
  (`CROSSING_DISTANCES`) asks: on course and its max advance that far."""
  return on_course(episode) and (
    episode['max_advance'] >= CROSSING_DISTANCES[measure]()
  )


def seed_value(episodes: scores_lib.Episodes, measure: str) -> float | None:
  """One seed's mean of `measure` over its test episodes; a crossing
  measure (`CROSSING_DISTANCES`) counts an episode as 1 when it is on
  course and gets that far."""
  if measure in CROSSING_DISTANCES:
    episodes = [{measure: float(crossed(e, measure))} for e in episodes]
  return statistics.seed_mean(episodes, measure)


def side_values(
  side: Side, measure: str, scores: scores_lib.Scores
) -> tuple[list[float], list[runs_lib.RunStatus]]:
  """(each finished seed's mean of `measure` on its test episodes, the
  pending runs) of one side of a claim; a fixed side's one value is its
  mean over the same test episodes."""
  values = [
    value
    for source in sources(side, scores)
    if (value := seed_value(scores.get(source, side.tested_on), measure))
    is not None
  ]
  if side.trained_on is None:
    return values, []
  specs = runs_lib.specs_for(
    (side.method,), (side.trained_on,), scores.protocol.seeds
  )
  return values, scores.pending_of(specs)


def claim_rows(
  claims: Sequence[Claim], scores: scores_lib.Scores, rule: verdicts.Rule
) -> list[dict[str, Any]]:
  """Each claim's verdict, with both sides' spreads and the paper's; the
  claims' `needs` measured."""
  rows = []
  for claim in claims:
    ours, ours_pending = side_values(claim.ours, claim.measure, scores)
    theirs, theirs_pending = side_values(claim.theirs, claim.measure, scores)
    if claim.theirs.fixed:
      (reference,) = theirs
      verdict = verdicts.ahead_of_reference(
        ours, reference, claim.higher_is_better, rule
      )
    else:
      verdict = verdicts.ahead(ours, theirs, claim.higher_is_better, rule)
    rows.append(
      {
        'claim': claim.group,
        'measure': claim.measure,
        'higher_is_better': claim.higher_is_better,
        'ours_side': claim.ours.describe(),
        'theirs_side': claim.theirs.describe(),
        'ours_values': ours,
        'theirs_values': theirs,
        'theirs_fixed': claim.theirs.fixed,
        'pending': [p.describe() for p in ours_pending + theirs_pending],
        'paper_ours': claim.paper[0],
        'paper_theirs': claim.paper[1],
        'source': claim.source,
        **verdict,
      }
    )
  return rows


def verdict_counts(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
  """How many rows have each verdict (every verdict named, 0 or more)."""
  out = {
    v: 0
    for v in (
      verdicts.CONFIRMED,
      verdicts.REFUTED,
      verdicts.NOT_SEPARABLE,
      verdicts.PENDING,
    )
  }
  for r in rows:
    out[r['verdict']] += 1
  return out
