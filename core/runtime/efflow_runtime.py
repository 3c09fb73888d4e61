"""efflow's policy runtime from Python: act from a bundle that `efflow export` wrote.

A thin ctypes binding of libefflow_runtime (core/runtime/c_api.h); numpy arrays in and out.

    import numpy as np
    from efflow_runtime import Policy

    with Policy("policy.efpb") as policy:
        policy.reset(seed=42)
        while True:
            action = policy.act({"robot0_eef_pos": eef_pos, ...})   # np.ndarray, shape (7,)

The library is found through EFFLOW_RUNTIME_LIB (a path), then beside an installed copy of this
file (<prefix>/share/efflow/python -> <prefix>/lib*/libefflow_runtime.so), then the system's
library path.
"""

import ctypes
import ctypes.util
import glob
import os

import numpy as np

_STATUS = {
    0: "ok",
    1: "bad argument",
    2: "bad bundle",
    3: "bad state",
    4: "internal error",
}
_FLOAT32, _UINT8 = 0, 1


class EfflowError(RuntimeError):
    """A call the runtime refused; `status` is the C API's efflow_status."""

    def __init__(self, status, message):
        super().__init__(message)
        self.status = status


def _find_library():
    explicit = os.environ.get("EFFLOW_RUNTIME_LIB")
    if explicit:
        return explicit
    here = os.path.dirname(os.path.abspath(__file__))
    prefix = os.path.normpath(os.path.join(here, "..", "..", ".."))
    for candidate in sorted(glob.glob(os.path.join(prefix, "lib*", "**", "libefflow_runtime.so"),
                                      recursive=True)):
        return candidate
    found = ctypes.util.find_library("efflow_runtime")
    if found:
        return found
    raise OSError("libefflow_runtime not found: set EFFLOW_RUNTIME_LIB to its path")


def _load(path):
    lib = ctypes.CDLL(path)
    c_size_p = ctypes.POINTER(ctypes.c_size_t)
    lib.efflow_policy_open.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_void_p),
                                       ctypes.c_char_p, ctypes.c_size_t]
    lib.efflow_policy_close.argtypes = [ctypes.c_void_p]
    lib.efflow_policy_close.restype = None
    lib.efflow_policy_error.argtypes = [ctypes.c_void_p]
    lib.efflow_policy_error.restype = ctypes.c_char_p
    lib.efflow_policy_input_count.argtypes = [ctypes.c_void_p, c_size_p]
    lib.efflow_policy_input.argtypes = [
        ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_char_p),
        ctypes.POINTER(ctypes.c_int), c_size_p, ctypes.POINTER(ctypes.POINTER(ctypes.c_int64)),
        c_size_p]
    lib.efflow_policy_action_dim.argtypes = [ctypes.c_void_p, c_size_p]
    lib.efflow_policy_chunk_length.argtypes = [ctypes.c_void_p, c_size_p]
    lib.efflow_policy_nfe.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int)]
    lib.efflow_policy_reset.argtypes = [ctypes.c_void_p, ctypes.c_uint64]
    lib.efflow_policy_set_nfe.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.efflow_policy_set_input_f32.argtypes = [ctypes.c_void_p, ctypes.c_char_p,
                                                ctypes.c_void_p, ctypes.c_size_t]
    lib.efflow_policy_set_input_u8.argtypes = lib.efflow_policy_set_input_f32.argtypes
    lib.efflow_policy_act.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double),
                                      ctypes.c_size_t]
    for name in ("open", "input_count", "input", "action_dim", "chunk_length", "nfe", "reset",
                 "set_nfe", "set_input_f32", "set_input_u8", "act"):
        getattr(lib, "efflow_policy_" + name).restype = ctypes.c_int
    return lib


class Policy:
    """One policy bundle, opened for one control loop (not shared between threads)."""

    def __init__(self, path, library=None):
        self._lib = _load(library or _find_library())
        handle = ctypes.c_void_p()
        error = ctypes.create_string_buffer(1024)
        status = self._lib.efflow_policy_open(os.fsencode(path), ctypes.byref(handle), error,
                                              len(error))
        if status != 0:
            raise EfflowError(status, error.value.decode("utf-8", "replace"))
        self._handle = handle
        count = ctypes.c_size_t()
        self._check(self._lib.efflow_policy_input_count(self._handle, ctypes.byref(count)))
        self.inputs = {}
        for i in range(count.value):
            name, dtype = ctypes.c_char_p(), ctypes.c_int()
            rank, values = ctypes.c_size_t(), ctypes.c_size_t()
            shape = ctypes.POINTER(ctypes.c_int64)()
            self._check(self._lib.efflow_policy_input(
                self._handle, i, ctypes.byref(name), ctypes.byref(dtype), ctypes.byref(rank),
                ctypes.byref(shape), ctypes.byref(values)))
            self.inputs[name.value.decode()] = (
                np.float32 if dtype.value == _FLOAT32 else np.uint8,
                tuple(shape[k] for k in range(rank.value)))
        dim, steps = ctypes.c_size_t(), ctypes.c_size_t()
        self._check(self._lib.efflow_policy_action_dim(self._handle, ctypes.byref(dim)))
        self._check(self._lib.efflow_policy_chunk_length(self._handle, ctypes.byref(steps)))
        self.action_dim, self.chunk_length = dim.value, steps.value
        self._action = (ctypes.c_double * self.action_dim)()

    def _check(self, status):
        if status != 0:
            message = self._lib.efflow_policy_error(self._handle)
            raise EfflowError(status, message.decode("utf-8", "replace"))

    @property
    def nfe(self):
        value = ctypes.c_int()
        self._check(self._lib.efflow_policy_nfe(self._handle, ctypes.byref(value)))
        return value.value

    @nfe.setter
    def nfe(self, value):
        self._check(self._lib.efflow_policy_set_nfe(self._handle, int(value)))

    def reset(self, seed=0):
        """A new episode, deterministic for `seed`."""
        self._check(self._lib.efflow_policy_reset(self._handle, int(seed)))

    def act(self, observations):
        """This step's observations (name -> array of the input's shape) -> the action, (7,)."""
        for name, value in observations.items():
            if name not in self.inputs:
                raise EfflowError(1, "act: the policy has no input '%s' (it takes %s)"
                                  % (name, ", ".join(self.inputs)))
            dtype, shape = self.inputs[name]
            array = np.ascontiguousarray(value, dtype=dtype)
            if array.size != int(np.prod(shape)):
                raise EfflowError(1, "act: '%s' takes shape %s, got %s"
                                  % (name, shape, np.shape(value)))
            setter = (self._lib.efflow_policy_set_input_f32 if dtype == np.float32
                      else self._lib.efflow_policy_set_input_u8)
            self._check(setter(self._handle, name.encode(), array.ctypes.data, array.size))
        self._check(self._lib.efflow_policy_act(self._handle, self._action, self.action_dim))
        return np.array(self._action, dtype=np.float64)

    def close(self):
        if getattr(self, "_handle", None):
            self._lib.efflow_policy_close(self._handle)
            self._handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        self.close()
