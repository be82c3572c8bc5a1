"""Scale-out: one executor interface for batches of independent runs (local pool, Dask), `--cluster` and `--shard`."""
