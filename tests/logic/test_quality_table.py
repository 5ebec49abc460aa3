"""benchmarks/quality_table.py: the floors of Quality = Auto (issue 21) from one scene's figures."""
from benchmarks import quality_table as QT


def _row(auto, ms, fixed, own, high, kind="sample"):
    return {"scene": "s", "kind": kind, "auto": {"label": "cubic", "psnr": auto, "ms": ms},
            "fixed": {m: {"psnr": p, "ms": t} for m, (p, t) in zip(QT.METHODS, fixed)},
            "own_default": own, "own_high": high}


FIXED = [(40.0, 10.0), (44.0, 30.0), (47.0, 25.0), (50.0, 200.0)]    # linear, linear+sub3, cubic, cubic+sub3


def test_all_met():
    f = QT.floors(_row(49.5, 25.0, FIXED, 45.0, 48.0))
    assert QT.best_fixed(_row(49.5, 25.0, FIXED, 45.0, 48.0))[0] == "cubic+sub3"
    assert {k: ok for k, (ok, _) in f.items()} == {"best-1": True, "own+2": True, "high": True, "cost": True}


def test_each_floor_missed():
    f = QT.floors(_row(48.0, 150.0, FIXED, 47.0, 48.5))
    assert {k: ok for k, (ok, _) in f.items()} == {"best-1": False, "own+2": False, "high": False, "cost": False}
    assert "MISSED" in QT.summary([_row(48.0, 150.0, FIXED, 47.0, 48.5)])


def test_what_does_not_apply():
    # Eevee's own at high settings beats every fixed method: no 'high' floor; a test scene: no cost floor.
    f = QT.floors(_row(49.5, 150.0, FIXED, 45.0, 52.0, kind="test"))
    assert f["high"][0] is None and f["cost"][0] is None and f["best-1"][0] and f["own+2"][0]
    text = QT.table([_row(49.5, 150.0, FIXED, 45.0, 52.0, kind="test")])
    assert text.count("\n") == 2 and text.rstrip().endswith("| none |")
