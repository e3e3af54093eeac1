"""Many runs: the one process pool (crash handling, Ctrl-C, Dask), the JSONL results store with
resume, sweep files and their expansion, the sweep runner and the GQM measures of a sweep."""

__all__ = ["pool", "results_store", "sweep_file", "sweep_runner", "sweep_table"]
