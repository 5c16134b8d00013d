"""The same floating-point kernels on every x86-64 machine, so the same seed gives the same episode.

numpy and OpenBLAS pick their kernels by CPU at run time. On an AVX-512 machine numpy's float64
transcendental functions (sin, cos, exp, log, arctan2, ...) come from SVML and OpenBLAS runs its
SkylakeX kernels; on an AVX2 machine numpy calls the C library and OpenBLAS runs its Haswell kernels.
The two differ in the last bit of some results, and an exploration episode amplifies one bit into
another route: on aws_house, `nearest` completed 18 of 20 seeds on an AVX-512 machine and 19 of 20 on
the AVX2 machine that measured the project's tables (mean 737 vs 729 s).

:func:`pin_math_kernels` selects the AVX2-level kernels everywhere, through the variables both
libraries read when they load: ``NPY_DISABLE_CPU_FEATURES`` (numpy's AVX-512 dispatch targets) and
``OPENBLAS_CORETYPE=Haswell`` (only where the CPU has AVX2 and FMA, which the Haswell kernels need).
It runs when ``explorl`` is imported; with numpy already loaded it sets nothing (a half-pinned set
of kernels would be a third variant) and warns where that numpy runs AVX-512 kernels: import
explorl first. A value the user set is kept. ``EXPLORL_NATIVE_MATH=1`` leaves both libraries alone
(the fastest kernels of the machine, episodes that may differ from other machines'). No numpy here:
this module must run before numpy loads.
"""

from __future__ import annotations

import os
import platform
import sys

NATIVE_VAR = "EXPLORL_NATIVE_MATH"
NUMPY_AVX512 = "X86_V4 AVX512_ICL AVX512_SPR"
"""numpy >= 2.4's AVX-512 dispatch targets"""
NUMPY_AVX512_BEFORE_2_4 = "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"
"""the same targets under the names numpy < 2.4 dispatches"""


def _x86_64() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


def _numpy_before_2_4() -> bool:
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = (int(p) for p in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        return False
    return (major, minor) < (2, 4)


def _has_avx2_fma() -> bool:
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return {"avx2", "fma"} <= flags
    except OSError:
        pass
    return False


def pin_math_kernels() -> dict[str, str]:
    """Set the kernel variables (where unset) for the libraries loaded later; returns what it set."""
    native = os.environ.get(NATIVE_VAR, "") not in ("", "0")
    if native or not _x86_64():
        return {}
    want = {"NPY_DISABLE_CPU_FEATURES": NUMPY_AVX512_BEFORE_2_4 if _numpy_before_2_4() else NUMPY_AVX512}
    if sys.platform.startswith("linux") and _has_avx2_fma():
        want["OPENBLAS_CORETYPE"] = "Haswell"
    if "numpy" in sys.modules:
        # too late for numpy; setting the variables now would pin the libraries loaded later (scipy's
        # own OpenBLAS) and not numpy: a third set of kernels. All native instead, and said.
        if not kernels_pinned():
            import warnings

            warnings.warn(
                "explorl: numpy was imported before explorl and runs its AVX-512 kernels, so episodes "
                "may differ from other machines' (import explorl first, or set NPY_DISABLE_CPU_FEATURES="
                f"'{want['NPY_DISABLE_CPU_FEATURES']}' and OPENBLAS_CORETYPE=Haswell; {NATIVE_VAR}=1 "
                "silences this)",
                RuntimeWarning,
                stacklevel=3,
            )
        return {}
    done = {}
    for k, v in want.items():
        if k not in os.environ:
            os.environ[k] = v
            done[k] = v
    return done


def kernels_pinned() -> bool:
    """Whether the numpy in this process runs without its AVX-512 kernels: True on a CPU without
    them and off x86-64 (nothing to pin); on an AVX-512 CPU, False after ``EXPLORL_NATIVE_MATH=1`` or
    a numpy loaded before explorl."""
    if not _x86_64():
        return True
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features  # type: ignore[no-redef]
    if "X86_V4" in features:  # numpy >= 2.4: the group is the dispatch target (AVX512F stays listed)
        return not features["X86_V4"]
    return not (features.get("AVX512F", False) or features.get("AVX512_SKX", False))
