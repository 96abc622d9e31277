"""gaze_common.numerics: which kernels are pinned where, and that describe() reports the
kernels a process actually loaded (not the ones it was asked for)."""
import os
import subprocess
import sys

from gaze_common import numerics


def test_pins_on_x86_64_with_avx2_and_fma_only():
    assert numerics.pins("x86_64", {"sse2", "avx", "avx2", "fma"}) == numerics.X86_64_PINS
    assert numerics.pins("x86_64", {"sse2", "avx", "avx2"}) == {}        # no FMA: Haswell's kernels need it
    assert numerics.pins("aarch64", {"asimd", "fp"}) == {}
    assert numerics.pins("x86_64", set()) == {}                         # flags unknown: pin nothing


def test_pinned_env_keeps_what_the_user_set():
    flags = {"avx2", "fma"}
    env = numerics.pinned_env({"PATH": "/bin", "OPENBLAS_CORETYPE": "Zen"}, "x86_64", flags)
    assert env["OPENBLAS_CORETYPE"] == "Zen" and env["PATH"] == "/bin"
    assert env["NPY_DISABLE_CPU_FEATURES"] == numerics.X86_64_PINS["NPY_DISABLE_CPU_FEATURES"]
    assert numerics.pinned_env({"A": "1"}, "aarch64", flags) == {"A": "1"}


def test_cpu_flags_and_model_from_a_cpuinfo_file(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Some CPU 9000\nflags\t\t: fpu sse2 avx2 fma\n\n"
                    "processor\t: 1\nflags\t\t: fpu\n")
    assert numerics.cpu_flags(str(info)) == {"fpu", "sse2", "avx2", "fma"}
    assert numerics.cpu_model(str(info)) == "Some CPU 9000"
    assert numerics.cpu_flags(str(tmp_path / "none")) == set()


def _describe(**env):
    return subprocess.run([sys.executable, "-m", "gaze_common.numerics", "--describe"], check=True,
                          capture_output=True, text=True, env={**os.environ, **env}).stdout.strip()


def test_describe_reports_the_blas_kernels_the_process_loaded():
    # OpenBLAS loads its generic kernels for an old core name; threadpoolctl reads what
    # it did load, so a describe() that only echoed the environment would pass for both
    haswell, old = _describe(OPENBLAS_CORETYPE="Haswell"), _describe(OPENBLAS_CORETYPE="Prescott")
    assert "numpy" in haswell and "openblas" in haswell, haswell
    if "avx2" in numerics.cpu_flags() and "fma" in numerics.cpu_flags():
        assert haswell.endswith("openblas Haswell"), haswell
    assert old != haswell and "openblas Haswell" not in old, (old, haswell)


def test_exports_print_only_the_pins_not_set(monkeypatch, capsys):
    monkeypatch.setattr(numerics, "pins", lambda: {"OPENBLAS_CORETYPE": "Haswell", "X_PIN": "a b"})
    monkeypatch.setenv("OPENBLAS_CORETYPE", "Zen")
    monkeypatch.delenv("X_PIN", raising=False)
    assert numerics.main(["--exports"]) == 0
    assert capsys.readouterr().out == "export X_PIN='a b'\n"
    assert numerics.main(["--bogus"]) == 2
