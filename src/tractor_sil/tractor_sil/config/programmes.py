"""Excitation programmes (``config/excitation/``) compiled within the tractor's limits, and the rest
recorded after one ends.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tractor_sil.config.parameters import Parameters


def load_excitation(parameters: Parameters, program_file: Path | str) -> Any:
    """The excitation programme ``program_file`` compiled within the tractor's limits of ``parameters``."""
    from tractor_fuzzy_pid.excitation import load_programme

    controller = parameters["controller_node"]
    return load_programme(program_file, max_steer_angle=float(controller["max_steer_angle"]),
                          max_steer_rate=float(controller["max_steer_rate"]))


EXCITATION_STOP_TIME = 3.0  # [s] recorded after an excitation programme ends: the tractor comes to rest
