"""The CPU-dependent numerics of a trial, pinned where we can and recorded where we ran
(plain Python; numpy is imported only by ``describe``).

A trial is deterministic on one machine (docs/design.md, "Decision points and
lockstep"), but the same seed on another CPU can give another trial: the particle
filter, the strategies and the arm's inverse kinematics call BLAS (numpy's bundled
OpenBLAS picks its kernels for the CPU it finds at load time), and one last-digit
difference in a weight or a solve moves a resampling or an argmax, after which the
trial goes its own way. Measured on one machine (docs/determinism.md, "Determinism
across machines"): OpenBLAS's Haswell kernels against its Prescott ones change the trial of
seed 1000 (reward, 0.5 cm: 34 against 38 objects placed).

``pins`` names the kernels every x86-64 machine with AVX2 and FMA runs, so that machines
which differ only there run the same trial: OpenBLAS's Haswell kernels, and numpy's own
loops without their AVX-512 variants. Both are read when the libraries load, so they
must be in a process's environment before it starts: tools/env.sh exports them and the
sweep's workers put them into the environment of every graph they start. A value the
user exported is kept.
"""
import os
import platform
import sys

#: on x86-64 with AVX2 and FMA (every machine of ours): the kernels pinned
X86_64_PINS = {
    "OPENBLAS_CORETYPE": "Haswell",
    # numpy dispatches some loops to AVX-512 where it finds it; not on these machines,
    # so unmeasured here: the same precaution as for BLAS
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
}


def _cpuinfo(field, cpuinfo):
    """The first processor's ``field`` in /proc/cpuinfo, or None."""
    try:
        with open(cpuinfo, encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(field):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_flags(cpuinfo="/proc/cpuinfo"):
    """The CPU's feature flags, empty if unknown."""
    return set((_cpuinfo("flags", cpuinfo) or "").split())


def cpu_model(cpuinfo="/proc/cpuinfo"):
    return _cpuinfo("model name", cpuinfo) or platform.processor() or "unknown CPU"


def pins(machine=None, flags=None):
    """The environment variables that pin this machine's numerics ({} where we pin none:
    another architecture, or an x86-64 without AVX2 and FMA, whose kernels differ anyway)."""
    machine = platform.machine() if machine is None else machine
    flags = cpu_flags() if flags is None else flags
    if machine in ("x86_64", "AMD64") and {"avx2", "fma"} <= set(flags):
        return dict(X86_64_PINS)
    return {}


def pinned_env(env, machine=None, flags=None):
    """``env`` with the pins added (a value already in ``env`` is kept)."""
    out = dict(env)
    for k, v in pins(machine, flags).items():
        out.setdefault(k, v)
    return out


def describe():
    """What this process computes with, in one line: architecture and CPU, numpy's SIMD
    level, OpenBLAS's kernels. Two rows with the same seed and the same line ran the
    same numerics."""
    import numpy as np
    from threadpoolctl import threadpool_info
    blas = [f"{i.get('internal_api', '?')} {i.get('architecture', '?')}"
            for i in threadpool_info() if i.get("user_api") == "blas"]
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features  # not public API
        simd = [f for f in ("X86_V4", "X86_V3", "X86_V2", "ASIMD", "SVE") if features.get(f)][:1]
    except ImportError:
        simd = []
    return (f"{platform.machine()} {cpu_model()}; numpy {np.__version__} {simd[0] if simd else 'baseline'}; "
            f"{', '.join(blas) or 'no BLAS found'}")


def main(argv=None):
    """``python -m gaze_common.numerics --exports``: shell exports of the pins not already
    set (for tools/env.sh); ``--describe``: ``describe()``."""
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--exports"]:
        for k, v in pins().items():
            if k not in os.environ:
                print(f"export {k}='{v}'")
        return 0
    if argv == ["--describe"]:
        print(describe())
        return 0
    print("usage: python -m gaze_common.numerics --exports | --describe", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
