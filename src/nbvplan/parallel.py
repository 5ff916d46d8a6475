"""Run independent per-mesh tasks in this process, in worker processes, or on a Ray cluster.

Every task is a top-level function of one argument, so its result cannot depend on where it
ran: the results are the same, bit for bit, whatever the backend and the number of workers
(tests check this). Worker processes are started with ``spawn`` (Open3D and torch do not
survive ``fork``) and use one thread each, since the workers already fill the cores: torch's
intra-op threads are set to 1, and ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and
``MKL_NUM_THREADS`` are 1 in their environment (measured: two such workers side by side each run
as fast as one alone; with the libraries' default thread pools they slow each other down by a
fifth).

Ray (``pip install "nbvplan[ray]"``): ``ray_address="local"`` starts a private instance with
``workers`` CPUs; ``"auto"`` or ``"ray://host:10001"`` joins a running cluster, whose nodes need
nbvplan installed and the mesh paths readable.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from .errors import InputError

# torch, Ray and the process machinery are imported inside the functions that use it: importing this module (as the CLI does) stays fast.

ONE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Environment of worker processes: the native thread pools of NumPy's BLAS, Open3D and torch, and the splatting kernels' threads (:func:`nbvplan.raster_kernels.threads`), at one."""


HEAP_SETTINGS = {"M_TRIM_THRESHOLD": (-1, 1 << 34), "M_TOP_PAD": (-2, 256 << 20), "M_MMAP_THRESHOLD": (-3, 32 << 20)}
"""glibc ``mallopt`` settings of :func:`keep_freed_memory`: ``name: (param, value)``."""


def keep_freed_memory() -> bool:
    """Have glibc's allocator keep freed memory for reuse instead of handing it back to the system.

    The pipeline allocates and frees arrays of a few to tens of MB per view (rays, depth maps,
    voxel keys); by default glibc serves those with fresh ``mmap`` pages and returns them on free,
    so every view pays the kernel's page faults again. With allocations up to 32 MiB taken from
    the heap (``M_MMAP_THRESHOLD``), the heap never trimmed (``M_TRIM_THRESHOLD``) and grown 256
    MiB at a time (``M_TOP_PAD``), they are reused. Results are unchanged (only where memory comes
    from); the process keeps its peak memory until it exits. Measured on the 2-core CI machine:
    one house's oracle rollout 1.20x faster (``benchmarks/bench_allocator.py``), a 7-mesh
    two-worker data step 1.08x, a fit 1.02x. Returns whether the settings took (False off glibc,
    where this does nothing).
    """
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    return all(mallopt(param, value) == 1 for param, value in HEAP_SETTINGS.values())


def _one_thread(fn: Callable, arg):
    import torch

    torch.set_num_threads(1)
    keep_freed_memory()
    return fn(arg)


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which stops the pool (one message, no worker tracebacks)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _call(job):
    fn, arg = job
    return _one_thread(fn, arg)


def check_backend(workers: int, ray_address: str | None) -> None:
    """Refuse a worker count below 1, and ``--ray`` without Ray installed, before any work."""
    if workers < 1:
        raise InputError(f"--workers {workers} is not positive; give 1 or more processes")
    if ray_address is not None and importlib.util.find_spec("ray") is None:
        raise InputError('--ray needs Ray; install it with: pip install "nbvplan[ray]"')


def run_tasks(fn: Callable, args: Sequence, workers: int = 1, ray_address: str | None = None, ordered: bool = False) -> Iterator[tuple[int, object]]:
    """Yield ``(i, fn(args[i]))`` for every task, as each finishes (in input order if ``ordered``).

    An exception in a task is raised here, in the caller, once its result is reached.
    """
    check_backend(workers, ray_address)
    if not args:
        return
    if ray_address is not None:
        yield from _run_ray(fn, args, workers, ray_address, ordered)
    elif workers == 1 or len(args) == 1:
        for i, a in enumerate(args):
            yield i, fn(a)
    else:
        import multiprocessing as mp

        jobs = [(fn, a) for a in args]
        with _environment(ONE_THREAD_ENV), mp.get_context("spawn").Pool(min(workers, len(args)), initializer=_ignore_sigint) as pool:
            if ordered:
                yield from enumerate(pool.imap(_call, jobs))
            else:
                indexed = pool.imap_unordered(_indexed_call, list(enumerate(jobs)))
                yield from indexed


@contextmanager
def _environment(env: dict[str, str]) -> Iterator[None]:
    """Set environment variables while the pool's processes are spawned (they inherit them)."""
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _indexed_call(item):
    i, job = item
    return i, _call(job)


def _run_ray(fn, args, workers, address, ordered):
    import ray

    started = False
    if not ray.is_initialized():
        runtime_env = {"env_vars": ONE_THREAD_ENV}
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, logging_level="ERROR", log_to_driver=False, runtime_env=runtime_env)
        else:
            ray.init(address=address, logging_level="ERROR", log_to_driver=False, runtime_env=runtime_env)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_one_thread)
        refs = [remote.remote(fn, a) for a in args]
        index = {r: i for i, r in enumerate(refs)}
        if ordered:
            for i, r in enumerate(refs):
                yield i, ray.get(r)
            return
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                yield index[r], ray.get(r)
    finally:
        if started:
            ray.shutdown()
