"""MuJoCo's `mj_step` called from compiled code, on MjData given by address.

The batched environment steps B rats in one compiled call: controller,
physics and the task's step rule for every rat, with no Python in between
(`rat_suite.batched`). Compiled code cannot take MjModel / MjData objects,
so it takes their C addresses (`MjModel._address`, `MjData._address`, and
the addresses of `ctrl` and `sensordata`) and calls the very `mj_step` of
the library the Python bindings load: the same function on the same data as
`mujoco.mj_step`, so the same bits.

Each helper is a plain Python function (it runs as such under
`NUMBA_DISABLE_JIT=1`) with a numba implementation registered beside it.
The function's address is an argument, not a global, so the kernels that
call it stay cacheable across processes (the overloads are compiled into
each caller, and cached with it).
"""

import ctypes
import os

from llvmlite import ir
import mujoco
import numba
from numba import types
from numba.extending import intrinsic
from numba.extending import overload
import numpy as np


def _library() -> ctypes.CDLL:
  folder = os.path.dirname(mujoco.__file__)
  names = [n for n in os.listdir(folder) if n.startswith('libmujoco.so')]
  if not names:
    raise ImportError(f'No libmujoco.so in {folder}: cannot call mj_step.')
  # The bindings link this very file: dlopen returns the loaded copy.
  return ctypes.CDLL(os.path.join(folder, sorted(names)[0]))


_MJ_STEP = _library().mj_step
_MJ_STEP.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
_MJ_STEP.restype = None

MJ_STEP_ADDRESS = ctypes.cast(_MJ_STEP, ctypes.c_void_p).value
"""Address of the loaded library's `mj_step(const mjModel*, mjData*)`."""


def mj_step_at(step_address: int, model_address: int, data_address: int):
  """`mj_step(model, data)` with everything given by address."""
  del step_address  # Python calls the library's function directly.
  _MJ_STEP(
    ctypes.c_void_p(int(model_address)), ctypes.c_void_p(int(data_address))
  )


def float64_view(address: int, size: int) -> np.ndarray:
  """The `size` float64 values at `address` (an MjData field), writable."""
  pointer = ctypes.cast(int(address), ctypes.POINTER(ctypes.c_double))
  return np.ctypeslib.as_array(pointer, (int(size),))


@intrinsic
def _call_void2(typingctx, function, first, second):
  """Calls the C function at `function` with two pointer arguments."""
  del typingctx
  signature = types.void(types.uintp, types.uintp, types.uintp)

  def codegen(context, builder, sig, args):
    del sig
    pointer = ir.IntType(8).as_pointer()
    function_type = ir.FunctionType(ir.VoidType(), [pointer, pointer])
    callee = builder.inttoptr(args[0], function_type.as_pointer())
    builder.call(
      callee,
      [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)],
    )
    return context.get_dummy_value()

  return signature, codegen


@intrinsic
def _float64_pointer(typingctx, address):
  del typingctx
  signature = types.CPointer(types.float64)(types.uintp)

  def codegen(context, builder, sig, args):
    del sig
    return builder.inttoptr(
      args[0], context.get_value_type(types.CPointer(types.float64))
    )

  return signature, codegen


@overload(mj_step_at)
def _mj_step_at_compiled(step_address, model_address, data_address):
  def implementation(step_address, model_address, data_address):
    _call_void2(step_address, model_address, data_address)

  return implementation


@overload(float64_view)
def _float64_view_compiled(address, size):
  from numba import carray  # pylint: disable=g-import-not-at-top

  def implementation(address, size):
    return carray(_float64_pointer(address), (size,))

  return implementation


def data_addresses(models, datas) -> np.ndarray:
  """(B, 4) uint64 rows: model, data, ctrl and sensordata addresses.

  The arrays stay valid while the MjModel / MjData objects live: keep them.
  """
  return np.array(
    [
      [
        model._address,
        data._address,
        data.ctrl.ctypes.data,
        data.sensordata.ctypes.data,
      ]
      for model, data in zip(models, datas)
    ],
    dtype=np.uint64,
  )


@numba.njit(cache=True, nogil=True)
def physics_kernel(
  step_address,
  addresses,
  rows,
  targets,
  actuator_ids,
  nu,
  n_substeps,
  nsensordata,
  raw,
):
  """Rats `rows`: ctrl[actuator_ids] = targets[k], n_substeps of mj_step,
  then raw[k] = their sensordata. Rat by rat, each on its own MjData (the
  `data_addresses` rows): bit for bit `mujoco.mj_step` on each."""
  for k in range(rows.shape[0]):
    i = rows[k]
    ctrl = float64_view(addresses[i, 2], nu)
    for j in range(actuator_ids.shape[0]):
      ctrl[actuator_ids[j]] = targets[k, j]
    for _ in range(n_substeps):
      mj_step_at(step_address, addresses[i, 0], addresses[i, 1])
    sensordata = float64_view(addresses[i, 3], nsensordata)
    for j in range(nsensordata):
      raw[k, j] = sensordata[j]
