"""``import explorl`` pins numpy's and OpenBLAS's kernels, so an AVX-512 machine computes what an AVX2
machine computes (explorl._portable). Each case runs in a fresh interpreter: the pin acts only
before numpy loads."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

from explorl import _portable as portable
from explorl._portable import _has_avx2_fma

pytestmark = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64"), reason="the pin is for x86-64 kernels"
)

_KERNELS = """
import json, math, os, sys
import explorl
import numpy as np
from explorl._portable import kernels_pinned
x = np.random.default_rng(0).uniform(-20.0, 20.0, 200_000)
y = np.random.default_rng(1).uniform(0.01, 50.0, 200_000)
ref = {
    "sin": [math.sin(v) for v in x], "cos": [math.cos(v) for v in x],
    "exp": [math.exp(v) for v in x], "log": [math.log(v) for v in y],
}
got = {"sin": np.sin(x), "cos": np.cos(x), "exp": np.exp(x), "log": np.log(y)}
diff = {k: int(np.count_nonzero(got[k] != np.array(ref[k]))) for k in ref}
env = {k: os.environ.get(k) for k in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
from threadpoolctl import threadpool_info
blas = [i.get("architecture") for i in threadpool_info() if i.get("internal_api") == "openblas"]
print(json.dumps({"pinned": kernels_pinned(), "diff": diff, "env": env, "blas": blas}))
"""


def _run(extra_env: dict[str, str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
    env.pop("EXPLORL_NATIVE_MATH", None)
    env.update(extra_env)
    out = subprocess.run(
        [sys.executable, "-c", _KERNELS], env=env, capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_numpy_computes_what_the_c_library_computes_once_explorl_is_imported() -> None:
    res = _run({})
    assert res["pinned"]
    assert res["env"]["NPY_DISABLE_CPU_FEATURES"]
    # numpy's float64 sin, cos, exp and log are then the C library's, bit for bit, as on an AVX2 CPU
    # (numpy's AVX-512 SVML kernels differ from it in 0.1-5 % of these values)
    assert res["diff"] == {"sin": 0, "cos": 0, "exp": 0, "log": 0}
    if _has_avx2_fma():  # and OpenBLAS runs its Haswell kernels, not its AVX-512 ones
        assert res["env"]["OPENBLAS_CORETYPE"] == "Haswell"
        assert all(a == "Haswell" for a in res["blas"])


def test_a_users_own_setting_is_kept_and_native_math_leaves_the_kernels_alone() -> None:
    own = _run({"OPENBLAS_CORETYPE": "Sandybridge"})
    assert own["env"]["OPENBLAS_CORETYPE"] == "Sandybridge"
    native = _run({"EXPLORL_NATIVE_MATH": "1"})
    assert native["env"] == {"NPY_DISABLE_CPU_FEATURES": None, "OPENBLAS_CORETYPE": None}


def test_numpy_loaded_first_on_an_avx512_machine_is_warned_about() -> None:
    code = "import warnings; warnings.simplefilter('always'); import numpy; import explorl"
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
    env.pop("EXPLORL_NATIVE_MATH", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0
    # the unpinned kernels, judged by the same test as the warning's, without importing the package
    probe = (
        "import importlib.util, numpy; "
        f"spec = importlib.util.spec_from_file_location('p', {portable.__file__!r}); "
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); print(m.kernels_pinned())"
    )
    pinned = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True).stdout
    if pinned.strip() == "False":
        assert "numpy was imported before explorl" in out.stderr
    else:  # nothing to pin on this CPU: no warning
        assert "numpy was imported before explorl" not in out.stderr
