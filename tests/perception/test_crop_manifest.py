"""A crop set's manifest (simulated or real data) is checked row by row before any image is read."""

from __future__ import annotations

import csv

import pytest

from perception.data import REQUIRED, load_crops

GOOD = {"sample_id": "s0", "sequence": "0", "crop_file": "crops/s0.png", "box_x0": "10", "box_y0": "10",
        "box_x1": "30", "box_y1": "25", "crop_x0": "0", "crop_y0": "0", "loaded": "1", "payload": "hanging",
        "distance_m": "42.5", "model": "phantom", "image_width": "1920", "image_height": "1080", "fx": "1104.3"}


def _write(folder, **changes):
    folder.mkdir(exist_ok=True)
    with open(folder / "manifest.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(REQUIRED))
        w.writeheader()
        w.writerow(GOOD)
        w.writerow({**GOOD, "sample_id": "s1", **changes})
    return folder


@pytest.mark.parametrize(("changes", "message"), [
    ({"distance_m": "abc"}, "line 3, column distance_m: 'abc' is not a number"),
    ({"box_x0": "xyz"}, "line 3, column box_x0: 'xyz' is not a number"),
    ({"sequence": ""}, "line 3, column sequence: '' is not an integer"),
    ({"distance_m": "nan"}, "line 3, column distance_m: nan is not allowed; expected a finite number > 0"),
    ({"distance_m": "-5"}, "line 3, column distance_m: -5.0 is not allowed"),
    ({"fx": "0"}, "line 3, column fx: 0.0 is not allowed"),
    ({"loaded": "2"}, "line 3, column loaded: 2 is not allowed; expected 0 or 1"),
    ({"payload": "heavy"}, "line 3, column payload: 'heavy' is not allowed; choose one of ['none', 'attached'"),
    ({"payload": "none"}, "line 3: loaded 1 contradicts payload 'none'"),
    ({"box_x1": "5"}, "line 3: the box (10.0, 10.0, 5.0, 25.0) is empty"),
])
def test_a_bad_value_is_named_by_file_line_and_column(tmp_path, changes, message):
    folder = _write(tmp_path / "set", **changes)
    with pytest.raises(ValueError) as err:
        load_crops(folder)
    assert message in str(err.value) and str(folder / "manifest.csv") in str(err.value)


def test_a_manifest_that_is_not_utf8_text_is_named(tmp_path):
    folder = tmp_path / "bin"
    folder.mkdir()
    (folder / "manifest.csv").write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(ValueError, match="is not UTF-8 CSV text"):
        load_crops(folder)


def test_good_rows_pass_the_checks_and_only_then_the_crops_are_read(tmp_path):
    folder = _write(tmp_path / "ok")  # both rows good; no crop image exists
    with pytest.raises(ValueError, match="crop .*s0.png' is missing or unreadable"):
        load_crops(folder)
