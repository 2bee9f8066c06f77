"""Experiments on the master: the case catalogue, the paper's study and its report, Dask sweeps and the executor."""
