"""Scale-out on dask.distributed: batch hit detection over many recordings.

- :func:`detect`: every file of a folder / glob / list, one task per file (a long continuous
  trace in pieces cut at exact seams), results as a partitioned Parquet dataset plus one
  catalogue, failures in an errors table, re-runs skip what is current;
- :func:`cluster`: the ``distributed.Client`` used (LocalCluster of single-threaded worker
  processes by default, or any scheduler by address), shared with :func:`dem.sweep`;
- :class:`Progress`: the whole-batch progress bar.

How to run on a laptop, an existing dask cluster or SLURM: ``docs/scale.md``.
"""

from aekit.batch.cluster import WORKER_ENV, Progress, cluster, default_workers
from aekit.batch.hits import (DEFAULT_SPLIT, ERROR_COLUMNS, BatchResult, detect, resolve_inputs,
                              settings_key, sha256_file, split_trace)

__all__ = ["detect", "BatchResult", "cluster", "default_workers", "Progress", "WORKER_ENV",
           "DEFAULT_SPLIT", "ERROR_COLUMNS", "resolve_inputs", "settings_key", "sha256_file",
           "split_trace"]
