"""How fast this machine is at the moment, for records of wall-clock figures."""

from __future__ import annotations

import timeit

import numpy as np


def machine_reference() -> str:
    """Two fixed micro-benchmarks, printed beside the figures: on a shared machine the host's
    speed drifts (here by up to 2x within an hour), and these let a reader scale the figures."""
    A = np.eye(3)
    matmul = min(timeit.repeat(lambda: A @ A, number=5000, repeat=5)) / 5000 * 1e6
    loop = min(timeit.repeat(lambda: sum(range(100)), number=5000, repeat=5)) / 5000 * 1e6
    return f"3x3 numpy matmul {matmul:.2f} µs, Python sum(range(100)) {loop:.2f} µs"


def _spin(n: int) -> float:
    s = 0.0
    for i in range(n):
        s += i * 0.5
    return s


def parallel_scaling(n: int = 2_000_000, repeat: int = 3) -> float:
    """How much faster two processes finish two equal pure-Python jobs than one process does
    (best of ``repeat`` timings each): 2.0 on two free cores, less when the host shares them.
    The ceiling for ``--jobs 2``."""
    import time
    from concurrent.futures import ProcessPoolExecutor

    def best(fn) -> float:
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times)

    serial = best(lambda: (_spin(n), _spin(n)))
    with ProcessPoolExecutor(2) as pool:
        pool.submit(_spin, 1).result()  # start the workers before timing
        parallel = best(lambda: list(pool.map(_spin, [n, n])))
    return serial / parallel


#: The instruction-set extensions that change floating-point results (fused multiply-add, the
#: vector widths numpy, the engines and numba's compiled laws may use).
FP_FLAGS = ("sse2", "sse4_1", "sse4_2", "avx", "avx2", "fma", "fma4", "avx512f", "avx512dq",
            "avx512vl", "avx512bw", "neon", "asimd", "sve")  # fmt: skip


def cpu_identity() -> dict:
    """What a result's last digits depend on besides the code: the CPU model, its
    floating-point-relevant instruction-set flags, and the CPU numba compiles the laws for."""
    import platform

    model, flags = "", set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip()
                if key in ("model name", "Model", "cpu model") and not model:
                    model = value.strip()
                elif key in ("flags", "Features") and not flags:
                    flags = set(value.split())
    except OSError:  # not Linux: what the platform module says
        pass
    out = {"model": model or platform.processor() or platform.machine(), "fp_flags": sorted(f for f in FP_FLAGS if f in flags)}
    try:
        from llvmlite import binding

        out["numba_target"] = binding.get_host_cpu_name()
    except Exception:  # numba absent or its LLVM not loadable: nothing to record
        pass
    return out
