"""The workbench: a thin layer (CLI, viser scene, REST API) over `core`."""

from core.threads import prefer_passive_wait

prefer_passive_wait()   # before anything loads torch: OpenMP reads its wait policy once, at load (core/threads.py)
