"""Products and sums in one written order: the same bits on any machine.

numpy hands `@`, `np.dot`, `matmul` and `np.linalg.norm` of a vector to
BLAS, whose kernel (picked by the CPU, or by `OPENBLAS_CORETYPE`) chooses
how to block and sum a product, and its transcendental ufuncs (`np.tanh`,
`np.exp`, `np.arctan2`, ...) to SIMD code picked by the CPU's instruction
set: the last bits then depend on the machine, and contact dynamics turn a
last bit into a different episode. Every product, norm and activation that
reaches a result goes through here instead: plain loops, each sum taken in
ascending index order, compiled by numba without fast-math (no reordering,
no fused multiply-add), and tanh from the C library's scalar `tanh`, the
same one the simulator's own libm calls share (docs/twin.md, "What repeats
bit for bit").

numpy's own reductions (`sum`, `mean`, `std` along an axis) and elementwise
arithmetic are left to numpy: their order is fixed by numpy's code, not by
the CPU (tests/test_fixed_order.py holds them under every dispatch level).

Each kernel is compiled by `name = jit(name)` under its plain definition, as
`rat_suite.control.kernels` does, so that mutation testing (numba off) can
mutate its body.
"""

import math

import numba
import numpy as np


def jit(function):
  """`function` compiled as it stands: strict IEEE order, cached on disk."""
  return numba.njit(cache=True, nogil=True)(function)


def matmul_kernel(left, right, out):
  """out = left @ right for 2-D arrays, each entry summed over k upwards."""
  for r in range(left.shape[0]):
    for c in range(right.shape[1]):
      out[r, c] = 0.0
    for k in range(left.shape[1]):
      factor = left[r, k]
      for c in range(right.shape[1]):
        out[r, c] += factor * right[k, c]


matmul_kernel = jit(matmul_kernel)


def linear_tanh_kernel(thetas, means, inv_stds, observations, out):
  """out[b] = tanh(theta_b^T ((obs_b - mean_b) * inv_std_b)), summed upwards.

  means and inv_stds are (B, n), or (1, n) shared by every row. The
  normalised value of component i is formed before its product, as
  `(obs - mean) * inv_std` in numpy, and the products enter the sum in
  ascending i.
  """
  shared = means.shape[0] == 1
  for b in range(observations.shape[0]):
    row = 0 if shared else b
    for j in range(thetas.shape[2]):
      out[b, j] = 0.0
    for i in range(observations.shape[1]):
      normalised = (observations[b, i] - means[row, i]) * inv_stds[row, i]
      for j in range(thetas.shape[2]):
        out[b, j] += normalised * thetas[b, i, j]
    for j in range(thetas.shape[2]):
      out[b, j] = math.tanh(out[b, j])


linear_tanh_kernel = jit(linear_tanh_kernel)


def dense_kernel(inputs, weight, bias, apply_tanh, out):
  """out = inputs @ weight.T + bias (a torch Linear), then tanh if asked."""
  for b in range(inputs.shape[0]):
    for o in range(weight.shape[0]):
      total = 0.0
      for i in range(weight.shape[1]):
        total += inputs[b, i] * weight[o, i]
      total += bias[o]
      out[b, o] = math.tanh(total) if apply_tanh else total


dense_kernel = jit(dense_kernel)


def tanh_kernel(values, out):
  """out = tanh(values) elementwise, by the C library's scalar tanh."""
  flat_in = values.ravel()
  flat_out = out.ravel()
  for i in range(flat_in.shape[0]):
    flat_out[i] = math.tanh(flat_in[i])


tanh_kernel = jit(tanh_kernel)


def _float_array(value, name: str, ndim: int) -> np.ndarray:
  array = np.ascontiguousarray(value, dtype=np.float64)
  if array.ndim != ndim:
    raise ValueError(f'{name} must be {ndim}-D, got shape {array.shape}.')
  return array


def matmul(left, right) -> np.ndarray:
  """`left @ right` of 2-D float arrays (n, k) @ (k, m), in fixed order.

  A 1-D `right` (k,) is a column: the result is then (n,). Leading axes of
  `left` beyond two are not supported (reshape first).
  """
  right_array = np.ascontiguousarray(right, dtype=np.float64)
  vector = right_array.ndim == 1
  if vector:
    right_array = right_array[:, None]
  left_array = _float_array(left, 'left', 2)
  if right_array.ndim != 2:
    raise ValueError(
      f'right must be 1-D or 2-D, got shape {right_array.shape}.'
    )
  if left_array.shape[1] != right_array.shape[0]:
    raise ValueError(
      f'matmul: shapes {left_array.shape} and {np.shape(right)} do not '
      f'chain (left has {left_array.shape[1]} columns, right '
      f'{right_array.shape[0]} rows).'
    )
  out = np.empty((left_array.shape[0], right_array.shape[1]))
  matmul_kernel(left_array, right_array, out)
  return out[:, 0] if vector else out


def dot(left, right) -> float:
  """The inner product of two vectors, summed in ascending index order."""
  left_array = _float_array(left, 'left', 1)
  right_array = _float_array(right, 'right', 1)
  if left_array.shape != right_array.shape:
    raise ValueError(
      f'dot: vectors of {left_array.size} and {right_array.size} elements.'
    )
  return float(matmul(left_array[None], right_array)[0])


def norm(vector) -> float:
  """The Euclidean norm of a vector: sqrt (exact in IEEE) of `dot`."""
  return math.sqrt(dot(vector, vector))


def tanh(values) -> np.ndarray:
  """tanh elementwise by the C library, not numpy's SIMD (float64)."""
  array = np.ascontiguousarray(values, dtype=np.float64)
  out = np.empty_like(array)
  tanh_kernel(array, out)
  return out


def linear_tanh(
  thetas: np.ndarray,
  means: np.ndarray,
  inv_stds: np.ndarray,
  observations: np.ndarray,
) -> np.ndarray:
  """tanh(theta_b^T ((obs_b - mean_b) * inv_std_b)) for each row b.

  Shapes are not validated (the per-step path): thetas (B, n, m),
  observations (B, n), means and inv_stds (B, n), or (1, n) or (n,) for
  one shared by every row.
  """
  if means.ndim == 1:
    means, inv_stds = means[None], inv_stds[None]
  out = np.empty((observations.shape[0], thetas.shape[2]))
  linear_tanh_kernel(thetas, means, inv_stds, observations, out)
  return out


def dense(
  inputs: np.ndarray, weight: np.ndarray, bias: np.ndarray, apply_tanh: bool
) -> np.ndarray:
  """A linear layer `inputs @ weight.T + bias` (torch's layout), in float64.

  Args:
    inputs: (B, in) values.
    weight: (out, in), as `torch.nn.Linear.weight`.
    bias: (out,).
    apply_tanh: Whether a tanh follows the layer.
  """
  inputs = _float_array(inputs, 'inputs', 2)
  weight = _float_array(weight, 'weight', 2)
  bias = _float_array(bias, 'bias', 1)
  if weight.shape[1] != inputs.shape[1] or bias.shape != weight.shape[:1]:
    raise ValueError(
      f'dense: inputs {inputs.shape}, weight {weight.shape} and bias '
      f'{bias.shape} do not fit (weight is (out, in)).'
    )
  out = np.empty((inputs.shape[0], weight.shape[0]))
  dense_kernel(inputs, weight, bias, bool(apply_tanh), out)
  return out
