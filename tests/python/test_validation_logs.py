"""Reading measured logs: the format of measured-data.md, refusals naming file, row and column."""
import json

import numpy as np
import pandas as pd
import pytest

from vtvl.validation.logs import LogFormatError, read_log, write_log
from vtvl.files import default_path


def gimbal_frame(n=50):
    t = np.round(np.arange(1, n + 1) * 0.005, 6)
    df = pd.DataFrame({"time_s": t})
    for a in "xyz":
        df[f"cmd_gimbal_{a}_rad"] = 0.01
        df[f"meas_gimbal_{a}_rad"] = 0.0
    return df


def write(tmp_path, df, meta=None):
    data, side = write_log(tmp_path / "log", "gimbal_bench", df, default_path("vehicle"))
    if meta:
        m = json.loads(side.read_text())
        m.update(meta)
        side.write_text(json.dumps(m))
    return data


def test_a_valid_log_reads_with_empty_cells_and_extra_columns(tmp_path):
    df = gimbal_frame()
    df.loc[1::2, "meas_gimbal_y_rad"] = np.nan   # sampled at half the rate
    df["temperature_C"] = 21.0                   # unknown columns are kept
    log = read_log(write(tmp_path, df))
    assert log.kind == "gimbal_bench"
    assert log.data["meas_gimbal_y_rad"].notna().sum() == 25
    assert "temperature_C" in log.data.columns and log.extra_columns == ["temperature_C"]
    assert (tmp_path / "log.csv").read_text().splitlines()[2].count(",,") >= 1  # an empty cell on disk


def test_parquet_reads_like_csv(tmp_path):
    df = gimbal_frame()
    df.loc[3, "meas_gimbal_x_rad"] = np.nan
    data, _ = write_log(tmp_path / "p", "gimbal_bench", df, default_path("vehicle"), fmt="parquet")
    log = read_log(data)
    assert np.isnan(log.data.loc[3, "meas_gimbal_x_rad"]) and len(log.data) == 50


def test_missing_required_column_is_refused_naming_it(tmp_path):
    df = gimbal_frame().drop(columns=["meas_gimbal_z_rad"])
    with pytest.raises(LogFormatError, match=r"log\.csv: column meas_gimbal_z_rad: missing required column"):
        read_log(write(tmp_path, df))


def test_time_going_backwards_is_refused_with_row_and_column(tmp_path):
    df = gimbal_frame()
    df.loc[9, "time_s"] = df.loc[7, "time_s"]
    with pytest.raises(LogFormatError, match=r"log\.csv: row 10: column time_s: time not strictly increasing"):
        read_log(write(tmp_path, df))


def test_nan_in_a_sampled_cell_is_refused_with_row_and_column(tmp_path):
    path = write(tmp_path, gimbal_frame())
    lines = path.read_text().splitlines()
    cells = lines[5].split(",")
    cells[5] = "NaN"          # row 5, column meas_gimbal_y_rad
    lines[5] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogFormatError, match=r"row 5: column meas_gimbal_y_rad: NaN in a sampled cell"):
        read_log(path)


def test_nan_in_parquet_is_refused_but_null_is_not_sampled(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    df = gimbal_frame()
    tab = pa.Table.from_pandas(df, preserve_index=False)
    col = tab.column("meas_gimbal_x_rad").to_pylist()
    col[7] = float("nan")
    tab = tab.set_column(tab.schema.get_field_index("meas_gimbal_x_rad"), "meas_gimbal_x_rad", pa.array(col))
    _, side = write_log(tmp_path / "q", "gimbal_bench", df, default_path("vehicle"), fmt="parquet")
    pq.write_table(tab, tmp_path / "q.parquet")
    with pytest.raises(LogFormatError, match=r"q\.parquet: row 8: column meas_gimbal_x_rad: NaN"):
        read_log(tmp_path / "q.parquet")


def test_non_numeric_cell_is_refused(tmp_path):
    df = gimbal_frame().astype(object)
    df.loc[2, "cmd_gimbal_x_rad"] = "abc"
    with pytest.raises(LogFormatError, match=r"row 3: column cmd_gimbal_x_rad: not a number"):
        read_log(write(tmp_path, df))


@pytest.mark.parametrize("meta,msg", [
    ({"schema": "vtvl.measured-log/9"}, "schema: must be"),
    ({"kind": "wind_tunnel"}, "kind: must be one of"),
    ({"vehicle": "no_such_vehicle.json"}, "vehicle: 'no_such_vehicle.json' does not exist"),
    ({"vehicle": {"schema": "vtvl.vehicle/1"}}, "vehicle: "),
])
def test_bad_sidecar_is_refused(tmp_path, meta, msg):
    with pytest.raises(LogFormatError, match=msg):
        read_log(write(tmp_path, gimbal_frame(), meta))


def test_commands_are_a_zero_order_hold_table(tmp_path):
    df = gimbal_frame()
    df.loc[10:, "cmd_gimbal_y_rad"] = 0.05
    df.loc[11:20, "cmd_gimbal_y_rad"] = np.nan       # not sampled: held
    cmds = read_log(write(tmp_path, df)).commands()
    assert cmds["time_s"].iloc[0] == 0.0
    assert list(np.round(cmds["cmd_gimbal_y_rad"], 6)) == [0.01, 0.05]
    assert cmds["cmd_throttle"].eq(0).all()
