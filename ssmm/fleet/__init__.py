"""Fleet scale on Dask: many logs identified (identify_many), parameter sweeps (sweep)."""
