"""Many sequences on a Dask cluster (``stereotrack batch``): tasks, the runner, the batch report."""
