"""``tractor-sil identify`` from end to end: bag -> signals -> fits -> intervals -> profile, with
identified.yaml, identify.json and identify.png written. A bag of an angle-commanded steering
(``/tractor/cmd/ackermann``) gets its servo identified, a rate-commanded one the three models.
"""

from __future__ import annotations

import time
from pathlib import Path

from tractor_sil.analyse.identify.angle_bag import angle_signals_from_bag, is_angle_bag
from tractor_sil.analyse.identify.bag import signals_from_bag
from tractor_sil.analyse.identify.figure import write_figure
from tractor_sil.analyse.identify.report import profile_text
from tractor_sil.analyse.identify.result import Identification, identify_angle_signals, identify_signals


def identify_bag(bag: Path, out_dir: Path | None = None, plots: bool = True, force: bool = False) -> Identification:
    """Identify the tractor of ``bag``; with ``out_dir`` write identified.yaml, identify.json and
    identify.png there, unless every model is doubtful (:attr:`Identification.all_doubtful`)
    and not ``force``: then nothing is written."""
    started, cpu = time.perf_counter(), time.process_time()
    if is_angle_bag(bag):  # an angle-commanded steering: its servo (servo_fit.py)
        result = identify_angle_signals(angle_signals_from_bag(bag), str(bag))
    else:
        result = identify_signals(signals_from_bag(bag), str(bag))
    result.wall_time_s, result.cpu_time_s = time.perf_counter() - started, time.process_time() - cpu
    if out_dir is not None and (force or not result.all_doubtful):
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "identified.yaml").write_text(profile_text(result), encoding="utf-8")
        import json

        (out_dir / "identify.json").write_text(json.dumps(result.as_json(), indent=2) + "\n", encoding="utf-8")
        if plots:
            write_figure(result, out_dir / "identify.png")
    return result
