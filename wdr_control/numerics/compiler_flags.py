"""C compiler flags of the compiled CasADi functions on this machine: as fast as the
machine allows, never a different result.

* ``-fno-semantic-interposition``: CasADi's helpers (``casadi_sq``: ``x*x``) are exported
  functions, which ``-fPIC`` code calls through the symbol table unless this flag lets them be
  inlined (the plant's irregular-sea step: 1,500 calls per step, 30 % of its time);
* ``-fno-math-errno``: ``sqrt`` becomes the correctly rounded instruction, without the
  ``errno`` call path;
* where the running CPU has the x86-64-v3 instruction set (AVX2, FMA, ...; every processor
  in ``/proc/cpuinfo``) and the compiler knows it, ``-march=x86-64-v3 -ffp-contract=off``:
  wider registers and vector moves (the irregular-sea step ~20 % faster, the NMPC's horizon
  step ~12 %).  ``-ffp-contract=off`` forbids fusing ``a*b + c`` into an FMA (which rounds
  once instead of twice), so the results stay bit for bit those of the plain flags
  (``tests/test_plant_speed_equivalence.py``).

The flags are part of the compile cache's key (:mod:`.compile_cache`): a library built for
one instruction set is never loaded on a machine that lacks it.
"""

from __future__ import annotations

import os
import subprocess

from .compile_cache import compiler
from .memo import memo

#: added to the optimisation level on every machine (neither changes a result)
BASE_FLAGS = "-fno-semantic-interposition -fno-math-errno"
#: added where the CPU and the compiler have x86-64-v3 (see the module docstring)
X86_64_V3_FLAGS = "-march=x86-64-v3 -ffp-contract=off"

#: the CPU flags (``/proc/cpuinfo``) that x86-64-v3 requires
_V3_CPU_FLAGS = frozenset({"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"})


def cpu_supports_x86_64_v3(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """True when every processor listed in ``cpuinfo`` (Linux) has the x86-64-v3 flags;
    False elsewhere (no such file, another architecture)."""
    try:
        with open(cpuinfo) as fh:
            lines = [ln for ln in fh if ln.startswith("flags")]
    except OSError:
        return False
    return bool(lines) and all(set(ln.partition(":")[2].split()) >= _V3_CPU_FLAGS for ln in lines)


@memo(maxsize=1)
def _v3_usable() -> bool:
    """The CPU has x86-64-v3 and the compiler accepts its flags (checked once per process on
    an empty file)."""
    cc = compiler()
    if cc is None or not cpu_supports_x86_64_v3():
        return False
    try:
        done = subprocess.run(
            [cc, *X86_64_V3_FLAGS.split(), "-x", "c", "-c", "-o", os.devnull, os.devnull],
            capture_output=True,
            timeout=30,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


def fast_flags(opt: str = "-O2") -> str:
    """``opt`` (an optimisation level, e.g. ``-O1``) with :data:`BASE_FLAGS`, plus
    :data:`X86_64_V3_FLAGS` where usable on this machine."""
    flags = f"{opt} {BASE_FLAGS}"
    return f"{flags} {X86_64_V3_FLAGS}" if _v3_usable() else flags
