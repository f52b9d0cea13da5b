"""The console entry point (``flexbarrier``, ``python -m flexbarrier``).

Before numpy is imported it asks OpenBLAS for one thread, unless the user set
``OPENBLAS_NUM_THREADS`` already: the tool's parallel work is its own (worker processes, numba's
threads, Dask), never BLAS, and numpy's bundled OpenBLAS starting a thread per core costs
about 0.1 s of CPU at every start (issue 12: half of `flexbarrier --help`) and oversubscribes
the cores when each worker process starts its own. The library (``import flexbarrier``) sets
nothing: a program that imports it keeps its own BLAS set-up.
"""

import os


def run():
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from .cli import run as cli_run
    return cli_run()
