"""The README's headline cells by hand (`experiments.headline`)."""

from rat_suite.experiments import headline


def _outcome(mean, std, falls=0, episodes=30, label=None, seeds=3):
  return dict(
    mean=mean,
    std_over_seeds=std,
    falls=falls,
    episodes=episodes,
    label=mean if label is None else label,
    seeds=seeds,
  )


def test_cells_by_hand():
  assert headline.cell(_outcome(2.0756, 0.0622), 2.637) == '2.08 ± 0.06 [2.64]'
  # A spread that rounds to 0.00 keeps a third decimal.
  assert headline.cell(_outcome(0.6365, 0.0034), 0.732) == '0.64 ± 0.003 [0.73]'
  assert headline.cell(_outcome(0.7095, 0.0465, falls=9)) == (
    '0.71 ± 0.05, 9/30 fell'
  )
  # Most episodes fell: the table says so, as the paper's "fall down".
  fell = _outcome(0.07, 0.016, falls=30, label='fall down')
  assert headline.cell(fell) == 'falls (30/30)'
  assert headline.cell(fell, 'fall down') == 'falls (30/30) [falls]'
  assert headline.cell(None) == ''
  assert headline.cell(_outcome(1.0, None)) == '1.00'
  # Part way through a campaign: a cell of fewer seeds than the table's
  # most says how many it pools.
  one = _outcome(2.5509, None, episodes=10, seeds=1)
  assert headline.cell(one, None, 3) == '2.55, 1 seed'
  two = _outcome(2.5, 0.1, falls=2, episodes=20, seeds=2)
  assert headline.cell(two, None, 3) == '2.50 ± 0.10, 2/20 fell, 2 seeds'
  assert headline.cell(two, None, 2) == '2.50 ± 0.10, 2/20 fell'
  fell = _outcome(0.1, None, falls=10, episodes=10, label='fall down', seeds=1)
  assert headline.cell(fell, 'fall down', 3) == 'falls (10/10, 1 seed) [falls]'


def test_no_report_is_said(tmp_path):
  assert headline.render(str(tmp_path)) == f'_No report in {tmp_path} yet._'
