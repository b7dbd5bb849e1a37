"""The README's headline cells by hand (`experiments.headline`)."""

from rat_suite.experiments import headline


def _outcome(mean, std, falls=0, episodes=30, label=None):
  return dict(
    mean=mean,
    std_over_seeds=std,
    falls=falls,
    episodes=episodes,
    label=mean if label is None else label,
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


def test_no_report_is_said(tmp_path):
  assert headline.render(str(tmp_path)) == f'_No report in {tmp_path} yet._'
