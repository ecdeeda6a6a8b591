"""VG-SGP engine: one sensor frame in, surfaces, LNPs, costs and a motion command out.

The engine imports no UI: numpy/torch in, dataclasses out.
"""
