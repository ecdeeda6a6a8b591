"""Where and in what precision the engine computes."""

from __future__ import annotations

from typing import Literal

from pydantic import field_validator

from ._fields import Section, param


class EngineParams(Section):
    """torch device, float type and CPU threads."""

    device: str = param("cpu", help="torch device for the GPs: cpu, cuda or cuda:N.")
    dtype: Literal["float32", "float64"] = param(
        "float32", help="Float type of the GP computations (float64 is slower and exact to 1e-12).")
    threads: int = param(1, ge=0, le=256, step=1,
                         help="torch CPU threads of a run (0: the cores this process may use, its CPU affinity). "
                              "1 by default: a frame is many small operations, and on 2 cores a second thread made "
                              "the G-SGP slower (fit + predict 45 -> 53 ms, waking it costs more than it shares); the "
                              "cores are used by fitting the G-SGP and the visual SGPs side by side instead.")
    parallel_chains: bool = param(
        True, help="Fit the G-SGP and the visual SGPs side by side, one torch thread each, when both are due "
                   "and this process may use more than one core.")
    jitter: float = param(1e-6, ge=0.0, le=1.0, help="Jitter added to Kuu's diagonal, relative to s2.")

    @field_validator("device")
    @classmethod
    def _device(cls, value: str) -> str:
        if value != "cpu" and value != "cuda" and not (value.startswith("cuda:") and value[5:].isdigit()):
            raise ValueError(f"device must be cpu, cuda or cuda:N, not {value!r}")
        return value
