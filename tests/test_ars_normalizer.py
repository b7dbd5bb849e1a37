"""Tests of the observation statistics: batch moments, merging, normalising."""

import concurrent.futures
import pickle

import numpy as np
import pytest

from rat_suite.ars import normalizer


def _batch(seed: int, steps: int = 500, size: int = 5) -> np.ndarray:
  rng = np.random.default_rng(seed)
  # Offsets and scales far from (0, 1), as real sensors have.
  return rng.normal(
    loc=[1e3, -2.0, 0.0, 5.0, 1e-3][:size],
    scale=[1e-2, 3.0, 1.0, 1e2, 1e-4][:size],
    size=(steps, size),
  )


def _rollout_stats(seed: int) -> normalizer.ObservationStats:
  return normalizer.stats_from_batch(_batch(seed, steps=300 + seed))


def _bits(stats: normalizer.ObservationStats) -> bytes:
  return (
    np.float64(stats.count).tobytes()
    + stats.mean.tobytes()
    + stats.m2.tobytes()
  )


def test_stats_from_batch_equals_numpy_mean_and_var():
  batch = _batch(0)
  stats = normalizer.stats_from_batch(batch)
  assert stats.count == 500
  np.testing.assert_allclose(stats.mean, np.mean(batch, axis=0), rtol=1e-13)
  np.testing.assert_allclose(
    stats.population_variance, np.var(batch, axis=0), rtol=1e-12
  )
  np.testing.assert_allclose(
    stats.sample_std, np.std(batch, axis=0, ddof=1), rtol=1e-12
  )


def test_stats_of_1_2_3_4_hand_worked():
  # mean (1 + 2 + 3 + 4) / 4 = 2.5; squared deviations 2.25 + 0.25 + 0.25
  # + 2.25 = 5 = m2; population variance 5 / 4 = 1.25; sample variance
  # 5 / 3, sample std sqrt(5 / 3) = 1.2909944. The second column is the
  # first times -2 plus 10: mean 5, m2 4 * 5 = 20, sample std 2.5819889.
  stats = normalizer.stats_from_batch(
    np.array([[1.0, 8.0], [2.0, 6.0], [3.0, 4.0], [4.0, 2.0]])
  )
  assert stats.count == 4
  np.testing.assert_allclose(stats.mean, [2.5, 5.0], rtol=1e-15)
  np.testing.assert_allclose(stats.m2, [5.0, 20.0], rtol=1e-15)
  np.testing.assert_allclose(stats.population_variance, [1.25, 5.0])
  np.testing.assert_allclose(stats.sample_std, [1.2909944, 2.5819889])


def test_merge_hand_worked():
  # [1, 2] (mean 1.5, m2 0.5) and [3, 4] (mean 3.5, m2 0.5): delta = 2,
  # mean = 1.5 + 2 * 2 / 4 = 2.5, m2 = 0.5 + 0.5 + 2^2 * (2 * 2 / 4) = 5,
  # the statistics of [1, 2, 3, 4].
  halves = normalizer.merge_stats(
    normalizer.stats_from_batch(np.array([[1.0], [2.0]])),
    normalizer.stats_from_batch(np.array([[3.0], [4.0]])),
  )
  assert halves.count == 4
  np.testing.assert_allclose(halves.mean, [2.5])
  np.testing.assert_allclose(halves.m2, [5.0])
  # Uneven: [1] (mean 1, m2 0) and [2, 3, 4] (mean 3, m2 2): delta = 2,
  # mean = 1 + 2 * 3 / 4 = 2.5 (weighted by the second set's share),
  # m2 = 0 + 2 + 4 * (1 * 3 / 4) = 5.
  uneven = normalizer.merge_stats(
    normalizer.stats_from_batch(np.array([[1.0]])),
    normalizer.stats_from_batch(np.array([[2.0], [3.0], [4.0]])),
  )
  assert uneven.count == 4
  np.testing.assert_allclose(uneven.mean, [2.5])
  np.testing.assert_allclose(uneven.m2, [5.0])
  # One observation at a time, in order (a running update).
  running = normalizer.merge_all(
    normalizer.empty_stats(1),
    [
      normalizer.stats_from_batch(np.array([[x]])) for x in (1.0, 2.0, 3.0, 4.0)
    ],
  )
  np.testing.assert_allclose(running.mean, [2.5])
  np.testing.assert_allclose(running.m2, [5.0])


def test_normalize_hand_worked():
  # Statistics of [1, 2, 3, 4]: mean 2.5, sample std sqrt(5 / 3).
  # 4 -> 1.5 / 1.2909944 = 1.1618950; 1 -> -1.1618950; 2.5 -> 0.
  stats = normalizer.stats_from_batch(np.array([[1.0], [2.0], [3.0], [4.0]]))
  np.testing.assert_allclose(
    normalizer.normalize(stats, np.array([[4.0], [1.0], [2.5]]))[:, 0],
    [1.1618950, -1.1618950, 0.0],
    atol=1e-7,
  )
  mean, inverse = normalizer.normalization_arrays(stats)
  np.testing.assert_allclose(mean, [2.5])
  np.testing.assert_allclose(inverse, [1 / 1.2909944], rtol=1e-7)


def test_stats_of_an_empty_batch_are_empty():
  stats = normalizer.stats_from_batch(np.zeros((0, 4)))
  assert stats.count == 0 and stats.size == 4
  np.testing.assert_array_equal(stats.mean, np.zeros(4))
  np.testing.assert_array_equal(stats.m2, np.zeros(4))


def test_merge_of_two_batches_equals_stats_of_the_concatenation():
  a, b = _batch(1, steps=700), _batch(2, steps=300) + 0.5
  merged = normalizer.merge_stats(
    normalizer.stats_from_batch(a), normalizer.stats_from_batch(b)
  )
  whole = normalizer.stats_from_batch(np.concatenate([a, b]))
  assert merged.count == whole.count == 1000
  np.testing.assert_allclose(merged.mean, whole.mean, rtol=1e-12, atol=1e-12)
  np.testing.assert_allclose(merged.m2, whole.m2, rtol=1e-12, atol=1e-12)


def test_merge_of_many_uneven_batches_equals_the_concatenation():
  batches = [
    _batch(seed, steps=steps) for seed, steps in enumerate([1, 2, 50, 5000, 3])
  ]
  merged = normalizer.merge_all(
    normalizer.empty_stats(5),
    [normalizer.stats_from_batch(batch) for batch in batches],
  )
  whole = normalizer.stats_from_batch(np.concatenate(batches))
  assert merged.count == whole.count
  np.testing.assert_allclose(merged.mean, whole.mean, rtol=1e-12, atol=1e-12)
  np.testing.assert_allclose(merged.m2, whole.m2, rtol=1e-12, atol=1e-12)


def test_merging_with_empty_stats_is_exactly_the_identity():
  stats = normalizer.stats_from_batch(_batch(3))
  empty = normalizer.empty_stats(5)
  assert normalizer.merge_stats(empty, stats) is stats
  assert normalizer.merge_stats(stats, empty) is stats
  assert normalizer.merge_stats(empty, empty).count == 0


def test_stats_from_batch_does_not_depend_on_memory_layout():
  batch = _batch(4)
  reference = _bits(normalizer.stats_from_batch(batch))
  # The same values at another offset in a larger buffer, and in F order.
  buffer = np.empty(batch.size + 3)
  shifted = buffer[1 : 1 + batch.size].reshape(batch.shape)
  shifted[...] = batch
  assert _bits(normalizer.stats_from_batch(shifted)) == reference
  assert _bits(normalizer.stats_from_batch(np.asfortranarray(batch))) == (
    reference
  )


@pytest.mark.parametrize('workers', [1, 3])
def test_merge_in_fixed_order_is_bit_identical_whatever_the_workers(workers):
  seeds = list(range(8))
  # Reference: every rollout's statistics computed here, in order.
  expected = normalizer.merge_all(
    normalizer.empty_stats(5), [_rollout_stats(seed) for seed in seeds]
  )
  # Workers finish in any order; the results are put back in rollout order.
  with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
    futures = {
      pool.submit(_rollout_stats, seed): seed for seed in reversed(seeds)
    }
    by_seed = {
      futures[future]: future.result()
      for future in concurrent.futures.as_completed(futures)
    }
  merged = normalizer.merge_all(
    normalizer.empty_stats(5), [by_seed[seed] for seed in seeds]
  )
  assert _bits(merged) == _bits(expected)


def test_normalize_with_no_samples_passes_observations_through():
  stats = normalizer.empty_stats(3)
  observation = np.array([1.5, -2.0, 300.0])
  np.testing.assert_array_equal(
    normalizer.normalize(stats, observation), observation
  )
  mean, inverse = normalizer.normalization_arrays(stats)
  np.testing.assert_array_equal(mean, np.zeros(3))
  np.testing.assert_array_equal(inverse, np.ones(3))


def test_normalize_with_one_sample_only_centres():
  stats = normalizer.stats_from_batch(np.array([[1.0, 2.0, 3.0]]))
  np.testing.assert_array_equal(
    normalizer.normalize(stats, np.array([2.0, 2.0, 0.0])), [1.0, 0.0, -3.0]
  )


def test_normalize_divides_by_the_sample_std():
  batch = _batch(5)
  stats = normalizer.stats_from_batch(batch)
  observation = batch[17]
  expected = (observation - batch.mean(axis=0)) / batch.std(axis=0, ddof=1)
  np.testing.assert_allclose(
    normalizer.normalize(stats, observation), expected, rtol=1e-9
  )
  # A (T, n) batch is normalised row by row.
  assert normalizer.normalize(stats, batch).shape == batch.shape


def test_components_with_a_tiny_std_are_only_centred():
  batch = np.stack(
    [
      np.linspace(0.0, 1.0, 11),  # Spread 0.33.
      np.full(11, 7.0),  # Constant.
      7.0 + 1e-9 * np.arange(11),
    ],  # Std 3.3e-9, under 1e-7.
    axis=1,
  )
  stats = normalizer.stats_from_batch(batch)
  inverse = normalizer.inverse_std(stats)
  # 0, 0.1, ..., 1: mean 0.5, m2 = (25 + 16 + 9 + 4 + 1) * 2 / 100 = 1.1,
  # sample variance 1.1 / 10 = 0.11, 1 / sqrt(0.11) = 3.0151134.
  assert inverse[0] == pytest.approx(3.0151134, rel=1e-7)
  assert inverse[1] == 1.0 and inverse[2] == 1.0
  normalised = normalizer.normalize(stats, np.array([0.5, 8.0, 9.0]))
  np.testing.assert_allclose(normalised[1:], [1.0, 2.0 - 5e-9], rtol=1e-12)
  # A zero floor still never divides by zero.
  assert np.all(np.isfinite(normalizer.inverse_std(stats, std_floor=0.0)))
  # A higher floor treats the first component as untrustworthy too.
  assert normalizer.inverse_std(stats, std_floor=1.0)[0] == 1.0


def test_normalization_arrays_are_read_only():
  mean, inverse = normalizer.normalization_arrays(
    normalizer.stats_from_batch(_batch(6))
  )
  for array in (mean, inverse):
    with pytest.raises(ValueError):
      array[0] = 0.0


def test_stats_are_immutable_copies():
  mean, m2 = np.array([1.0, 2.0]), np.array([3.0, 4.0])
  stats = normalizer.ObservationStats(2, mean, m2)
  mean[0] = 99.0
  assert stats.mean[0] == 1.0
  assert isinstance(stats.count, float)
  with pytest.raises(ValueError):
    stats.m2[0] = 0.0
  with pytest.raises(AttributeError):
    stats.count = 5.0


@pytest.mark.parametrize(
  'count, mean, m2, message',
  [
    (-1, [0.0], [0.0], 'count must be finite and >= 0'),
    (np.nan, [0.0], [0.0], 'count must be finite and >= 0'),
    (1, [0.0, 1.0], [0.0], 'same shape'),
    (1, [[0.0]], [0.0], r'mean must be a 1-D array, got shape \(1, 1\)\.'),
    (1, [0.0], [[0.0]], r'm2 must be a 1-D array, got shape \(1, 1\)\.'),
    (2, [0.0], [-1.0], r'^m2 \(a sum of squared deviations\) must be >= 0\.$'),
    (2, [np.inf], [0.0], r'^mean and m2 must be finite\.$'),
    (2, [0.0], [np.nan], r'^mean and m2 must be finite\.$'),
  ],
)
def test_invalid_stats_are_rejected(count, mean, m2, message):
  with pytest.raises(ValueError, match=message):
    normalizer.ObservationStats(count, np.array(mean), np.array(m2))


def test_invalid_batches_and_sizes_are_rejected():
  with pytest.raises(ValueError, match=r'shape \(T, n\)'):
    normalizer.stats_from_batch(np.zeros(3))
  with pytest.raises(ValueError, match='finite'):
    normalizer.stats_from_batch(np.array([[0.0, np.nan]]))
  with pytest.raises(ValueError, match='sizes 2 and 3'):
    normalizer.merge_stats(normalizer.empty_stats(2), normalizer.empty_stats(3))
  with pytest.raises(ValueError, match='3 components'):
    normalizer.normalize(normalizer.empty_stats(3), np.zeros(4))
  with pytest.raises(ValueError, match='non-negative integer'):
    normalizer.empty_stats(-1)


def test_stats_survive_pickling_for_worker_processes():
  stats = normalizer.stats_from_batch(_batch(7))
  copy = pickle.loads(pickle.dumps(stats))
  assert _bits(copy) == _bits(stats)


def test_stats_hold_float64_copies_of_what_they_are_given():
  stats = normalizer.ObservationStats(2, [1, 2], [0, 8])
  assert stats.mean.dtype == np.float64 and stats.m2.dtype == np.float64
  np.testing.assert_array_equal(stats.sample_std, [0.0, np.sqrt(8.0)])


def test_float32_observations_are_averaged_in_float64():
  # 2^24 and 2^24 + 2 are float32 numbers, their mean 2^24 + 1 is not: in
  # float32 it would round to 2^24. The statistics keep it exactly.
  big = 2.0**24
  batch = np.array([[big], [big + 2.0]], dtype=np.float32)
  stats = normalizer.stats_from_batch(batch)
  assert stats.mean[0] == big + 1.0
  assert stats.m2[0] == 2.0  # (-1)^2 + 1^2.


def test_empty_stats_sizes():
  assert normalizer.empty_stats(0).size == 0
  assert normalizer.empty_stats(np.int64(3)).size == 3
  for bad in (True, -1, 2.5):
    with pytest.raises(
      ValueError, match=rf'size must be a non-negative integer, got {bad!r}\.'
    ):
      normalizer.empty_stats(bad)


def test_bad_batches_and_floors_are_explained():
  with pytest.raises(
    ValueError,
    match='observations must be finite: a NaN or inf would poison the '
    'statistics of the whole run.',
  ):
    normalizer.stats_from_batch(np.array([[0.0, np.inf]]))
  with pytest.raises(ValueError, match=r'std_floor must be >= 0, got -1\.0\.'):
    normalizer.inverse_std(normalizer.empty_stats(1), std_floor=-1.0)


def test_a_std_equal_to_the_floor_is_trusted():
  # Two samples 0 and 1: m2 = 0.5, sample std sqrt(0.5 / 1) = 0.7071...;
  # with the floor set to exactly that std it still divides.
  stats = normalizer.stats_from_batch(np.array([[0.0], [1.0]]))
  std = float(stats.sample_std[0])
  np.testing.assert_array_equal(
    normalizer.inverse_std(stats, std_floor=std), [1.0 / std]
  )
  # A floor above it: only centred. The floor reaches every entry point.
  floor = 1.0
  np.testing.assert_array_equal(normalizer.inverse_std(stats, floor), [1.0])
  _, inverse = normalizer.normalization_arrays(stats, std_floor=floor)
  np.testing.assert_array_equal(inverse, [1.0])
  np.testing.assert_array_equal(
    normalizer.normalize(stats, np.array([1.5]), std_floor=floor), [1.0]
  )
