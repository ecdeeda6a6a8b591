"""The workbench: a thin layer (CLI, viser scene, REST API) over `core`."""
