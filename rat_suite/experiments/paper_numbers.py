"""The paper's numbers, as printed, for the tables to set beside ours.

Distances are in metres; the paper gives no unit for Table V's clearance
nor for Table VI's accelerometer figures. Where a cell holds no distance,
the paper prints one of two words, which our tables use too (`FALL`,
`DEVIATION`; `statistics.outcome` says when).
"""

FALL = 'fall down'
DEVIATION = 'deviation'

# trained on: {tested on: final advance}
TABLE4: dict[str, dict[str, float | str]] = {
  'flat': {'flat': 2.637, 'planks': 0.435, 'hills': DEVIATION, 'logs': FALL},
  'planks': {'flat': 1.614, 'planks': 2.113, 'hills': DEVIATION, 'logs': FALL},
  'hills': {'flat': 0.882, 'planks': DEVIATION, 'hills': 2.026, 'logs': FALL},
  'logs': {'flat': 2.309, 'planks': DEVIATION, 'hills': FALL, 'logs': 1.932},
}

# tested on: {method: (maximum advance, maximum clearance)}; no clearance
# where the scene has no obstacle.
TABLE5: dict[str, dict[str, tuple[float | str, float | str | None]]] = {
  'random': {'ours': (1.344, None), 'rahme': (1.116, None)},
  'flat': {'ours': (1.538, None), 'rahme': (1.31, None)},
  'planks': {'ours': (0.7291, 0.196), 'rahme': (0.5545, 0.157)},
  'hills': {'ours': (0.8852, 0.407), 'rahme': (FALL, FALL)},
  'logs': {'ours': (0.7320, 0.120), 'rahme': (0.8438, 0.119)},
}

TABLE6_MEASURES = (
  'max_lateral_offset',
  'accelerometer_std_x',
  'accelerometer_std_y',
  'accelerometer_std_z',
)
"""Table VI's columns, as measures of `EpisodeMetrics` (`statistics`)."""

TABLE6 = {  # trained on: {method: the four TABLE6_MEASURES, on flat}
  'flat': {
    'ours': (0.181, 6.381, 6.181, 7.782),
    'rahme': (0.252, 8.959, 8.243, 11.715),
  },
  'random': {
    'ours': (0.549, 5.481, 5.802, 6.778),
    'rahme': (0.638, 8.088, 7.073, 11.065),
  },
}
