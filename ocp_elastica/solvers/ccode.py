"""C code of CasADi Functions: generated, compiled by the system's C compiler, kept per machine, loaded as
CasADi externals — at once (`compiled`, what `compiled=True` asks for) or on a background thread
(`background`, the default of a long warm sequence), whose result a Buffered adopts when it is ready.

The bits. The generated C performs the SX algorithm's operations one by one in the virtual machine's order
and calls the same libm; compiled with -O2 -ffp-contract=off (no fused multiply-add contraction, no
fast-math reassociation) its results are the virtual machine's bit for bit (tests/unit/test_ccode.py checks
it on the fused warm kernels of the peel and the arm scale). A background compile therefore changes only
how fast a result comes, never the result: which calls ran before the C code was ready does not show in any
answer.

The cache: $OCP_ELASTICA_CACHE (default ~/.cache/ocp-elastica), one shared object per code, named by the
SHA-256 of the code and the compiler flags, so a structure is compiled once per machine; written by an atomic
rename (concurrent compilers of the same code agree). A background compile runs in a separate process that renames its
result into the cache and removes its temporary directory itself: a Python process that exits before it
is done leaves a finished cache entry for the next one, never a partial file. An entry that is not a whole
shared object (its ELF headers name bytes past its end: dlopen would map it and die of SIGBUS) or that the
loader refuses is removed and compiled again. The symbolic lock is held across a fork (a child never inherits it taken).

OCP_ELASTICA_COMPILE: "background" (default) or "never" (no background compile; `compiled=True` still
compiles). No C compiler ($CC, else cc): everything stays on the virtual machine.
"""

from __future__ import annotations

import hashlib
import os
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from pathlib import Path

from ..nlp import SYMBOLIC

FLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
MODES = ("background", "never")
_BROKEN: list[bool] = []  # set once a compile failed: no compiler here, no further attempts
_QUEUE: list[Job] = []
_WAKE = threading.Condition()
_WORKER: list[threading.Thread] = []
_FINISHED: deque[dict] = deque(maxlen=64)  # the last background compiles: name, seconds, cached, ok

_CHILD = """
import hashlib, os, shutil, subprocess, sys, tempfile
cc, name, so, digest = sys.argv[1:5]
code = sys.stdin.buffer.read()
if hashlib.sha256(code).hexdigest() != digest:  # (the caller ended mid-write: nothing to compile)
    sys.exit(3)
tmp = tempfile.mkdtemp(dir=os.path.dirname(so), prefix=".build_")
try:
    src, out = os.path.join(tmp, name + ".c"), os.path.join(tmp, os.path.basename(so))
    with open(src, "wb") as f:
        f.write(code)
    subprocess.run([cc, *sys.argv[5:], src, "-o", out], check=True, capture_output=True, timeout=600)
    fd = os.open(out, os.O_RDONLY)
    try:
        os.fsync(fd)  # (on disk before the rename: no truncated object under the final name after a crash)
    finally:
        os.close(fd)
    os.replace(out, so)
finally:
    shutil.rmtree(tmp, ignore_errors=True)
"""


def mode() -> str:
    """OCP_ELASTICA_COMPILE's value ("background" where unset); SceneError-free: an unknown value is 'never'
    (a misspelt switch must not start compilers)."""
    value = os.environ.get("OCP_ELASTICA_COMPILE", "background").strip().lower()
    return value if value in MODES else "never"


def usable() -> bool:
    """Whether background compiles are on and no compile has failed on this machine in this process."""
    return not _BROKEN and mode() == "background"


def _cache() -> Path:
    return Path(os.environ.get("OCP_ELASTICA_CACHE", Path.home() / ".cache" / "ocp-elastica"))


def _source(fn) -> tuple[str, Path]:
    """fn's C code and the cache path of its shared object."""
    import casadi as ca

    with SYMBOLIC:  # (CasADi's symbolic objects are not thread-safe: the project's symbolic lock)
        cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
        cg.add(fn)
        code = cg.dump()
    key = hashlib.sha256("\n".join([*FLAGS, code]).encode()).hexdigest()[:20]  # (the flags too: the bits)
    return code, _cache() / f"{fn.name()}_{key}.so"


def _whole(so: Path) -> bool:
    """Whether the shared object at `so` is complete: an ELF file holding every segment and section its headers
    name (a truncated object would be mapped by dlopen and end the process with SIGBUS on first touch). Other
    formats (not Linux) are left to the loader."""
    try:
        with open(so, "rb") as f:
            head = f.read(64)
            size = os.fstat(f.fileno()).st_size
            if head[:4] != b"\x7fELF":
                return not sys.platform.startswith("linux") and size > 0
            wide, order = head[4] == 2, "<" if head[5] == 1 else ">"
            if wide:
                phoff, shoff = struct.unpack_from(order + "QQ", head, 0x20)
                phsize, phnum, shsize, shnum = struct.unpack_from(order + "HHHH", head, 0x36)
            else:
                phoff, shoff = struct.unpack_from(order + "II", head, 0x1C)
                phsize, phnum, shsize, shnum = struct.unpack_from(order + "HHHH", head, 0x2A)
            ends = [phoff + phsize * phnum, shoff + shsize * shnum]
            f.seek(phoff)
            table = f.read(phsize * phnum)
            fmt, at, length = (order + "IIQQQQ", 2, 5) if wide else (order + "IIIII", 1, 4)  # (p_offset, p_filesz)
            for i in range(phnum):  # (every segment's bytes in the file)
                record = struct.unpack_from(fmt, table, i * phsize)
                ends.append(record[at] + record[length])
    except (OSError, struct.error):
        return False
    return max(ends) <= size


def _discard(so: Path) -> None:
    """Remove a cache entry that cannot be loaded (a truncated or foreign file under the code's name)."""
    try:
        so.unlink()
    except OSError:
        pass


def _load(fn, so: Path):
    """The external at `so`; None where it is not a whole shared object or the loader refuses it (the entry is
    then removed, for a recompile)."""
    import casadi as ca

    if not _whole(so):
        _discard(so)
        return None
    try:
        with SYMBOLIC:
            return ca.external(fn.name(), str(so))
    except RuntimeError:
        _discard(so)
        return None


def _scratch(fn, code: str, so: Path) -> tuple[str, Path, Path]:
    """A temporary directory of the cache holding fn's code: (it, the source, the output path)."""
    so.parent.mkdir(parents=True, exist_ok=True)
    tmp = tempfile.mkdtemp(dir=so.parent, prefix=".build_")
    src = Path(tmp) / f"{fn.name()}.c"
    src.write_text(code)
    return tmp, src, Path(tmp) / so.name


def _compile_now(fn, code: str, so: Path) -> bool:
    """Compile in this process, to the end; whether the shared object is in the cache."""
    import shutil

    try:
        tmp, src, out = _scratch(fn, code, so)
    except OSError:  # (a cache directory that cannot be written)
        return False
    try:
        cmd = [os.environ.get("CC", "cc"), *FLAGS, str(src), "-o", str(out)]
        subprocess.run(cmd, check=True, capture_output=True, timeout=600)
        os.replace(out, so)
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return True


def _spawn(fn, code: str, so: Path) -> subprocess.Popen | None:
    """Start the compiler in a separate process, the code on its stdin (it makes its temporary directory,
    renames its result into the cache and removes the directory itself: a caller that ends at any moment
    leaves no partial file); None where it could not start."""
    data = code.encode()
    cmd = [sys.executable, "-c", _CHILD, os.environ.get("CC", "cc"), fn.name(), str(so),
           hashlib.sha256(data).hexdigest(), *FLAGS]
    try:
        so.parent.mkdir(parents=True, exist_ok=True)
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)  # (no pipe of the caller held open after it exits)
    except OSError:
        return None
    try:
        proc.stdin.write(data)
        proc.stdin.close()
    except OSError:  # (the child ended early)
        pass
    return proc


def compiled(fn):
    """`fn` as C code (compiled now where the cache does not hold it), loaded as a CasADi external; None where
    no compiler works."""
    try:
        code, so = _source(fn)
    except RuntimeError:  # (no cache directory: HOME unknown)
        return None
    if so.exists():
        ext = _load(fn, so)
        if ext is not None:
            return ext
    if not _compile_now(fn, code, so):
        _BROKEN.append(True)
        return None
    return _load(fn, so)


class Job:
    """A background compile of one Function: `done` once finished, `result` the external (None where it
    failed); `seconds` from the request to the result, `cached` whether the cache already held it."""

    def __init__(self, fn):
        self.fn, self.done, self.result, self.seconds, self.cached = fn, False, None, float("nan"), False
        self.name = fn.name()
        self._t0 = time.perf_counter()

    def run(self) -> None:
        try:
            code, so = _source(self.fn)
            self.cached = so.exists()
            if self.cached:
                self.result = _load(self.fn, so)
            if self.result is None:  # (not cached, or a cache entry that could not be loaded: removed)
                self.cached = False
                proc = _spawn(self.fn, code, so)
                if proc is None or proc.wait() != 0 or not so.exists():
                    _BROKEN.append(True)
                    return
                self.result = _load(self.fn, so)
        except Exception:  # noqa: BLE001 (a failed compile leaves the virtual machine in place)
            self.result = None
        finally:
            self.seconds = time.perf_counter() - self._t0
            _FINISHED.append({"name": self.name, "seconds": self.seconds, "cached": self.cached,
                              "ok": self.result is not None})
            self.fn = None  # (the graph is not kept alive by a finished job)
            with _WAKE:
                self.done = True
                _WAKE.notify_all()


def _work() -> None:
    while True:
        with _WAKE:
            while not _QUEUE:
                _WAKE.wait()
            job = _QUEUE[0]
        job.run()
        with _WAKE:
            _QUEUE.pop(0)
            _WAKE.notify_all()


def background(fn) -> Job | None:
    """A Job compiling `fn` on the background thread (one compile at a time, in request order); None where
    background compiles are off (OCP_ELASTICA_COMPILE=never) or failed before."""
    if not usable():
        return None
    job = Job(fn)
    with _WAKE:
        if not _WORKER or not _WORKER[0].is_alive():  # (a forked child has no worker: start its own)
            _WORKER[:] = [threading.Thread(target=_work, name="ocp-elastica-compile", daemon=True)]
            _WORKER[0].start()
        _QUEUE.append(job)
        _WAKE.notify_all()
    return job


def wait(timeout: float | None = None) -> bool:
    """Block until every background compile requested so far is done (or `timeout` seconds passed): True
    where none is pending. For benchmarks and scripts that time a steady state."""
    end = None if timeout is None else time.monotonic() + timeout
    with _WAKE:
        while _QUEUE:
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                return False
            _WAKE.wait(left)
    return True


def pending() -> int:
    """The number of background compiles not yet done."""
    with _WAKE:
        return len(_QUEUE)


def finished() -> list[dict]:
    """The last (up to 64) background compiles of this process, oldest first: {"name", "seconds" (from the
    request to the loaded external), "cached" (the per-machine cache held it), "ok"}."""
    with _WAKE:
        return list(_FINISHED)


def _after_fork() -> None:
    """In a forked child: no worker, no lock held by the parent's worker, the parent's queue dropped (its
    jobs stay not done there: those Buffereds keep the virtual machine), and its finished list (finished():
    this process's compiles)."""
    global _WAKE
    _WAKE = threading.Condition()
    _QUEUE.clear()
    _WORKER.clear()
    _FINISHED.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)
    # The project's symbolic lock is held across a fork (taken before, released on both sides): a fork while
    # the compile thread (or any other) generates code under it would leave the child a lock nobody releases.
    os.register_at_fork(before=SYMBOLIC.acquire, after_in_parent=SYMBOLIC.release,
                        after_in_child=SYMBOLIC.release)
