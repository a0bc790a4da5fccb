"""Compile CasADi functions to C once and reuse the shared objects (a disk cache).

CasADi's virtual machine evaluates the planner's pipeline ~5x slower than compiled C. The
generated C source is hashed (together with the compiler flags), so the cache is keyed on
exactly what would be compiled: a change of the model, the node count or CasADi itself gives
a new entry. The cache lives in ``$BIPED_CACHE_DIR`` or ``~/.cache/biped_locomotion``.
If no C compiler is found, callers get ``None`` and keep the virtual machine.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np

DEFAULT_FLAGS = ("-O1", "-fPIC", "-shared")


def cache_dir() -> Path:
    root = (os.environ.get("BIPED_CACHE_DIR")
            or os.path.join(Path.home(), ".cache", "biped_locomotion"))
    return Path(root) / f"casadi-{ca.__version__}"


def cached_functions() -> list[str]:
    """The names of the compiled functions in the cache (sorted; empty without a cache)."""
    return sorted(p.name for p in cache_dir().glob("*.so")) if cache_dir().exists() else []


def compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def compile_functions(functions: dict[str, ca.Function], flags=DEFAULT_FLAGS,
                      progress=None) -> dict[str, ca.Function] | None:
    """Compiled (external) versions of ``functions``, built on first use, in parallel.

    ``progress``: optional callable receiving a one-line status message.
    Returns None when no compiler is available.
    """
    cc = compiler()
    if cc is None:
        return None
    out: dict[str, ca.Function] = {}
    jobs = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn in functions.items():
            gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            gen.add(fn)
            gen.generate(tmp + os.sep)
            source = Path(tmp, f"{name}.c").read_bytes()
            digest = hashlib.sha256(source + " ".join(flags).encode()).hexdigest()[:20]
            target = cache_dir() / f"{name}-{digest}.so"
            if not target.exists():
                jobs.append((name, Path(tmp, f"{name}.c"), target))
            out[name] = target
        if jobs:
            if progress:
                progress(f"compiling {len(jobs)} CasADi function(s) to C "
                         f"(once; cached in {cache_dir()})")
            cache_dir().mkdir(parents=True, exist_ok=True)

            def build(job):
                name, src, target = job
                partial = target.with_suffix(f".{os.getpid()}.tmp")
                subprocess.run([cc, *flags, str(src), "-o", str(partial), "-lm"], check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                os.replace(partial, target)          # atomic: concurrent builders are safe

            with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:
                list(pool.map(build, jobs))
    return {name: ca.external(name, str(path)) for name, path in out.items()}


class BufferedFunction:
    """A single-input, single-output CasADi Function evaluated on fixed numpy buffers.

    ``x`` (the input's nonzeros) is written by the caller, ``call()`` evaluates and ``y`` (the
    output, column-major, shape ``(rows, cols)``) holds the result. Uses CasADi's
    FunctionBuffer (a few microseconds per call instead of tens) when available.
    """

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self.x = np.zeros(fn.nnz_in(0))
        self._ybuf = np.zeros(fn.nnz_out(0))
        rows, cols = fn.size_out(0)
        self.y = self._ybuf.reshape(cols, rows).T          # a view: column-major
        try:
            self._fb, self._eval = fn.buffer()
            self._fb.set_arg(0, memoryview(self.x))
            self._fb.set_res(0, memoryview(self._ybuf))
        except Exception:                                   # older CasADi: plain calls
            self._fb = None

    def call(self) -> np.ndarray:
        if self._fb is not None:
            self._eval()
        else:
            self._ybuf[:] = np.asarray(self.fn(self.x), dtype=float).reshape(-1, order="F")
        return self.y
