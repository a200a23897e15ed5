"""lsm_plot: the figures of an lsm run folder (`lsm plot DIR`, or `python3 -m lsm_plot DIR`)."""
