"""Before the physics: the actions of a batch of rats to their servos' ctrl.

The first half of a step of the locomotion task's rule (`step_rule.StepRule`
drives it): the action check and Rahme et al.'s action filter
(`commands_kernel`), the compiled controller of a curve interface, each rat
at its own time and on its own swing memory (`curve_targets_kernel`), and the
servo timing, a zero-order hold and a latency (`servo_kernel`). Every kernel
is elementwise along the rows: row k never depends on the others.
"""

import numpy as np

from rat_suite.control import kernels


def filter_command(previous: float, action: float, weight: float) -> float:
  """Rahme et al.'s action filter, one value: weight * previous + (1 -
  weight) * action (their 0.7 and 0.3 is weight 0.7). The state's previous
  action stays the policy's own output; the filtered command is what the
  controller gets. Compiled as it stands for `commands_kernel`."""
  return weight * previous + (1.0 - weight) * action


_filter_command = kernels.jit(filter_command)


def commands_kernel(rows, actions, filter_weight, previous, commands):
  """False, nothing written, if an action is outside [-1, 1] (or NaN);
  else the commands of rats `rows` (row k: rat rows[k]), filtered when the
  weight is positive, the filter's memory updated."""
  m, n = actions.shape
  for k in range(m):
    for j in range(n):
      if not (actions[k, j] >= -1.0 and actions[k, j] <= 1.0):
        return False
  for k in range(m):
    i = rows[k]
    for j in range(n):
      if filter_weight > 0.0:
        command = _filter_command(previous[i, j], actions[k, j], filter_weight)
        previous[i, j] = command
        commands[k, j] = command
      else:
        commands[k, j] = actions[k, j]
  return True


commands_kernel = kernels.jit(commands_kernel)


def curve_targets_kernel(
  rows,
  commands,
  step_counts,
  control_timestep,
  latch,
  swing_actions,
  in_swing,
  targets,
  clamped,
  *curve_step_fields,
):
  """The compiled controller for rats `rows`: each row's curve kernel call
  at its own time, on its own swing memory (`kernels`; `curve_step_fields`: the
  interface's `kernels.CurveStep`, splatted)."""
  times = np.empty(1)
  for k in range(rows.shape[0]):
    i = rows[k]
    times[0] = step_counts[i] * control_timestep
    kernels.curve_joint_targets_kernel(
      commands[k : k + 1],
      times,
      latch,
      swing_actions[i : i + 1],
      in_swing[i : i + 1],
      targets[k : k + 1],
      clamped[k : k + 1],
      *curve_step_fields,
    )


curve_targets_kernel = kernels.jit(curve_targets_kernel)


def servo_kernel(
  rows,
  targets,
  history,
  step_counts,
  hold_steps,
  latency_steps,
  standing,
  timed,
  actuator_ids,
  ctrl,
):
  """What each servo of rats `rows` acts on, into their ctrl.

  Timed servos take a new command every `hold_steps` control steps and act
  on it `latency_steps[i]` steps later, the standing pose until the first
  arrives (`history[i]` holds the recent targets); untimed ones act on the
  targets at once."""
  size = history.shape[1]
  for k in range(rows.shape[0]):
    i = rows[k]
    if not timed:
      for j in range(actuator_ids.shape[0]):
        ctrl[i, actuator_ids[j]] = targets[k, j]
      continue
    t = step_counts[i]
    history[i, t % size] = targets[k]
    late = t - latency_steps[i]
    for j in range(actuator_ids.shape[0]):
      if late < 0:
        applied = standing[j]
      else:
        applied = history[i, ((late // hold_steps) * hold_steps) % size, j]
      ctrl[i, actuator_ids[j]] = applied


servo_kernel = kernels.jit(servo_kernel)


def servo_commands(
  targets: np.ndarray,
  history: np.ndarray,
  step_counts: np.ndarray,
  hold_steps: int,
  latency_steps: np.ndarray,
  standing: np.ndarray,
) -> np.ndarray:
  """What each servo acts on this step, given the controller's targets
  (`servo_kernel` on its own, for rats 0 .. B-1).

  A servo takes a new command every `hold_steps` control steps (zero-order
  hold: a 20 ms analogue pulse is 10 steps of 2 ms) and acts on it
  `latency_steps` steps later; before its first command arrives it holds the
  standing pose it settled in.

  Args:
    targets: (B, joints) the controller's targets at this step.
    history: (B, hold_steps + the largest latency, joints) each rat's recent
      targets, updated in place (zeros at an episode's start).
    step_counts: (B,) the steps taken so far this episode.
    hold_steps: Control steps per command pulse, >= 1.
    latency_steps: (B,) each rat's latency this episode, in control steps.
    standing: (joints,) the settled pose's servo targets.
  """
  targets = np.ascontiguousarray(targets, dtype=np.float64)
  applied = np.empty_like(targets)
  rows = np.arange(len(targets), dtype=np.int64)
  servo_kernel(
    rows,
    targets,
    history,
    np.ascontiguousarray(step_counts, np.int64),
    int(hold_steps),
    np.ascontiguousarray(latency_steps, np.int64),
    np.ascontiguousarray(standing, np.float64),
    True,
    np.arange(targets.shape[1], dtype=np.int64),
    applied,
  )
  return applied
