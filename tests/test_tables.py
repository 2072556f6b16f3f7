"""`visforce.tables`: CSV + Parquet tables, typed columns, exact round trips, atomic writes."""

from __future__ import annotations

import csv
import math
import struct

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from visforce.tables import column_type, csv_text, write_table

ROWS = [
    {"run": 0, "seed": 2**62 + 7, "x": 0.1, "name": "completed", "ok": True, "v": [1.0, 2.5]},
    {"run": 1, "seed": 5, "x": float("nan"), "name": None, "ok": False, "v": None},
    {"run": 2, "seed": None, "x": None, "name": "diverged", "ok": None, "v": [3.0]},
    {"run": 3, "seed": 9, "x": 1 / 3, "name": 'a, "quoted" one', "ok": True, "v": [0.0]},
    {"run": 4, "seed": 11, "x": 5, "name": "x", "ok": True, "v": [-1.0], "extra": "dropped"},
    {"run": 5, "seed": 13, "x": float("inf"), "name": "y", "ok": True},  # v missing: None
]
COLS = ["run", "seed", "x", "name", "ok", "v", "empty"]


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def test_parquet_round_trip_is_exact_and_typed(tmp_path):
    paths = write_table(ROWS, COLS, tmp_path, "t")
    assert paths == [tmp_path / "t.csv", tmp_path / "t.parquet"]
    table = pq.read_table(paths[1])
    assert table.column_names == COLS
    types = {f.name: f.type for f in table.schema}
    assert types["run"] == pa.int64() and types["seed"] == pa.int64()
    assert types["x"] == pa.float64()  # one int among floats: the column is float
    assert types["name"] == pa.string() and types["v"] == pa.string()
    assert types["ok"] == pa.bool_()
    assert types["empty"] == pa.float64()  # no value at all
    cols = table.to_pydict()
    assert cols["run"] == [0, 1, 2, 3, 4, 5]
    assert cols["seed"] == [2**62 + 7, 5, None, 9, 11, 13]  # 63-bit seeds survive; None is null
    x = cols["x"]
    assert x[2] is None  # None -> null, not NaN
    assert math.isnan(x[1])  # NaN stays NaN, not null
    for got, want in zip(x, [r["x"] for r in ROWS], strict=True):
        if want is not None:
            assert _bits(got) == _bits(float(want))  # floats bit-exact
    assert cols["name"] == ["completed", None, "diverged", 'a, "quoted" one', "x", "y"]
    assert cols["ok"] == [True, False, None, True, True, True]
    assert cols["v"] == ["[1.0, 2.5]", None, "[3.0]", "[0.0]", "[-1.0]", None]
    assert cols["empty"] == [None] * 6


def test_csv_format_is_the_sweeps(tmp_path):
    write_table(ROWS, COLS, tmp_path, "t")
    text = (tmp_path / "t.csv").read_text()
    # the documented format: repr floats, empty None, true/false, JSON lists, quoted commas
    assert text.splitlines() == [
        "run,seed,x,name,ok,v,empty",
        '0,4611686018427387911,0.1,completed,true,"[1.0, 2.5]",',
        "1,5,nan,,false,,",
        "2,,,diverged,,[3.0],",
        '3,9,0.3333333333333333,"a, ""quoted"" one",true,[0.0],',
        "4,11,5,x,true,[-1.0],",
        "5,13,inf,y,true,,",
    ]
    assert text.endswith("\n") and "\r" not in text
    # floats read back bit for bit from the CSV too
    with open(tmp_path / "t.csv", newline="") as fh:
        back = list(csv.DictReader(fh))
    assert _bits(float(back[3]["x"])) == _bits(1 / 3)


def test_csv_matches_what_visforce_sweep_writes(tmp_path):
    """The same rows give the same bytes as the sweep table."""
    from visforce.scenario import load_scenario
    from visforce.sweep import parse_vary, run_sweep

    base = load_scenario("planar", ["sim.duration=0.05"])
    varies = [parse_vary("gains.alpha=uniform(0.2, 2.0)")]
    rows = run_sweep(base, 2, varies, tmp_path, progress=False, figures=False)
    header = (tmp_path / "sweep.csv").read_text().splitlines()[0].split(",")
    assert csv_text(rows, header) == (tmp_path / "sweep.csv").read_text()


def test_numpy_scalars_and_column_types():
    assert column_type([np.int64(3), None, 4]) == "int64"
    assert column_type([np.float64(0.5), 1]) == "float64"
    assert column_type([True, np.bool_(False)]) == "bool"
    assert column_type([True, 1]) == "string"  # a bool among ints is not silently a number
    assert column_type(["a", 1.0]) == "string"
    assert column_type([None, None]) == "float64"
    rows = [{"a": np.int64(3), "b": np.float32(0.5)}]
    assert csv_text(rows, ["a", "b"]) == "a,b\n3,0.5\n"


def test_duplicate_columns_refused_and_no_stray_files(tmp_path):
    with pytest.raises(ValueError, match="duplicate"):
        write_table(ROWS, ["run", "run"], tmp_path, "t")
    write_table(ROWS, COLS, tmp_path / "new" / "dir", "t")  # folder created
    names = sorted(p.name for p in (tmp_path / "new" / "dir").iterdir())
    assert names == ["t.csv", "t.parquet"]  # no temporary left behind


def test_rewrite_replaces_the_table(tmp_path):
    write_table(ROWS, COLS, tmp_path, "t")
    write_table(ROWS[:2], ["run"], tmp_path, "t")
    assert pq.read_table(tmp_path / "t.parquet").to_pydict() == {"run": [0, 1]}
    assert (tmp_path / "t.csv").read_text() == "run\n0\n1\n"
