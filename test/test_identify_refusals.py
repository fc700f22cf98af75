"""``tractor-sil identify`` on a bag it cannot trust: a tracking run is named as one, and a bag on
which every model is doubtful writes no profile unless ``--force``."""

from __future__ import annotations

import pytest

import tractor_sil.analyse.identify.pipeline as pipeline
from tractor_sil.analyse.identify.estimates import FIT_PARAMETERS, Estimate, FitReport, _not_identified
from tractor_sil.analyse.identify.result import Identification
from tractor_sil.cli.main import main


@pytest.fixture(scope="module")
def tracking_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("tracking") / "run"
    assert main(["run", "--scenario", "straight", "--controller", "improved", "--duration", "12", "--no-plots",
                 "--out", str(out), "--quiet"]) == 0
    return out


def test_a_tracking_bag_is_named_as_not_an_excitation_run(tracking_bag, tmp_path, capsys):
    main(["identify", str(tracking_bag), "--out", str(tmp_path / "id"), "--no-plots"])
    assert "this bag is not an excitation run (its controller is 'improved')" in capsys.readouterr().err


def all_doubtful(signals, bag="<signals>"):
    fits = [FitReport(name, _not_identified(names, "the bag does not constrain it")) for name, names in FIT_PARAMETERS.items()]
    return Identification(bag, fits, [], 12.0)


def test_every_model_doubtful_writes_nothing_and_exits_1_unless_forced(tracking_bag, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(pipeline, "identify_signals", all_doubtful)
    out = tmp_path / "id"
    assert main(["identify", str(tracking_bag), "--out", str(out), "--no-plots"]) == 1
    err = capsys.readouterr().err
    assert "every model is doubtful on this bag (steering: identified nothing" in err and "nothing written" in err
    assert not (out / "identified.yaml").exists()
    assert main(["identify", str(tracking_bag), "--out", str(out), "--no-plots", "--force"]) == 0
    assert "written anyway (--force)" in capsys.readouterr().err
    assert (out / "identified.yaml").is_file()


def test_a_fit_is_doubtful_when_it_identifies_nothing_or_explains_the_bag_badly():
    good = Estimate("steer_lag", 0.2, low=0.19, high=0.21)
    result = Identification("b", [FitReport("steering", [good], nrmse_held_out=0.01),
                                  FitReport("drive", [Estimate("drive_lag", 0.3, low=0.29, high=0.31)], nrmse_held_out=0.2),
                                  FitReport("yaw", _not_identified(["yaw_gain"], "x"))], [], 1.0)
    assert result.doubtful(result.fits[0]) is None
    assert "NRMSE 0.200" in result.doubtful(result.fits[1])
    assert result.doubtful(result.fits[2]) == "identified nothing"
    assert not result.all_doubtful
