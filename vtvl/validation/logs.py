"""Reading measured logs (../shared/docs/measured-data.md): NAME.csv or
NAME.parquet with the NAME.json sidecar.

Every violation of the format is refused with a `LogFormatError` naming the
file, the row and the column. Rows are counted as data rows from 1 (the first
row after the CSV header is row 1; for CSV the file line is row + 1).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

import numpy as np
import pandas as pd

SCHEMA = "vtvl.measured-log/1"
KINDS = ("gimbal_bench", "thrust_bench", "flight")

CMD_GIMBAL = ["cmd_gimbal_x_rad", "cmd_gimbal_y_rad", "cmd_gimbal_z_rad"]
MEAS_GIMBAL = ["meas_gimbal_x_rad", "meas_gimbal_y_rad", "meas_gimbal_z_rad"]
GYRO = ["gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s"]
ACCEL = ["accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"]
ATT = ["att_qw", "att_qx", "att_qy", "att_qz"]
POS = ["pos_n_m", "pos_e_m", "pos_d_m"]
VEL = ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]
ENGINE = ["cmd_engine_on"]                  # 0 or 1: the engine switch commanded
LANDING = ["height_agl_m", "leg_contact"]   # altimeter [m]; 0 or 1, any leg switch closed
BINARY = ["cmd_engine_on", "leg_contact"]   # columns whose samples are 0 or 1

REQUIRED = {
    "gimbal_bench": ["time_s"] + CMD_GIMBAL + MEAS_GIMBAL,
    "thrust_bench": ["time_s", "cmd_throttle", "meas_thrust_N"],
    "flight": ["time_s"] + CMD_GIMBAL + ["cmd_throttle"] + GYRO + POS + VEL,
}
OPTIONAL = {
    "gimbal_bench": [],
    "thrust_bench": ENGINE,
    "flight": MEAS_GIMBAL + ACCEL + ATT + ENGINE + LANDING,
}
ALL_KNOWN = (["time_s"] + CMD_GIMBAL + ["cmd_throttle"] + MEAS_GIMBAL + ["meas_thrust_N"] + GYRO + ACCEL + ATT + POS
             + VEL + ENGINE + LANDING)
COMMAND_COLUMNS = CMD_GIMBAL + ["cmd_throttle"]


class LogFormatError(ValueError):
    """A measured log that breaks the format; the message names file, row and column."""


@dataclass
class MeasuredLog:
    """A validated measured log."""
    kind: str                        # gimbal_bench | thrust_bench | flight
    data: pd.DataFrame               # samples; NaN = not sampled; extra columns kept
    meta: dict                       # the sidecar as read
    vehicle: dict                    # the vehicle document (validated)
    data_path: Path | None = None    # NAME.csv / NAME.parquet
    meta_path: Path | None = None    # NAME.json
    extra_columns: list = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.data_path.name if self.data_path else "<log>"

    @property
    def columns(self) -> list[str]:
        """The known columns this log has (required + optional present)."""
        return [c for c in REQUIRED[self.kind] + OPTIONAL[self.kind] if c in self.data.columns]

    def commands(self) -> pd.DataFrame:
        """The commands as a zero-order-hold table (time_s + the four cmd_* columns).

        A command cell that is empty holds the last value; before the first
        sample of a command its first value is used. Missing command columns
        of a kind (the bench kinds) are zero.
        """
        d = self.data
        out = pd.DataFrame({"time_s": d["time_s"].to_numpy(float)})
        for c in COMMAND_COLUMNS:
            if c in d.columns:
                out[c] = d[c].ffill().bfill().to_numpy(float)
            else:
                out[c] = 0.0
        vals = out[COMMAND_COLUMNS].to_numpy()
        keep = np.ones(len(out), bool)
        keep[1:] = np.any(vals[1:] != vals[:-1], axis=1)
        cmds = out[keep].reset_index(drop=True)
        cmds.loc[0, "time_s"] = 0.0  # the first command holds from t = 0
        return cmds


def _err(file: Path | str, row: int | None, column: str | None, msg: str) -> LogFormatError:
    where = str(file)
    if row is not None:
        where += f": row {row}"
    if column is not None:
        where += f": column {column}"
    return LogFormatError(f"{where}: {msg}")


def _sidecar_paths(path: Path) -> tuple[Path, Path]:
    """(data file, sidecar) for any of NAME, NAME.csv, NAME.parquet, NAME.json."""
    path = Path(path)
    if path.suffix in (".csv", ".parquet"):
        data, meta = path, path.with_suffix(".json")
    elif path.suffix == ".json":
        meta = path
        data = next((path.with_suffix(s) for s in (".csv", ".parquet") if path.with_suffix(s).exists()),
                    path.with_suffix(".csv"))
    else:
        meta = path.with_name(path.name + ".json")
        data = next((path.with_name(path.name + s) for s in (".csv", ".parquet")
                     if path.with_name(path.name + s).exists()), path.with_name(path.name + ".csv"))
    return data, meta


def read_meta(meta_path: Path) -> tuple[dict, dict]:
    """(sidecar, vehicle document) with the schema, kind and vehicle checked."""
    import vtvl
    from vtvl._core import InputError
    try:
        meta = json.loads(Path(meta_path).read_text())
    except OSError as e:
        raise _err(meta_path, None, None, f"cannot read the sidecar: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise _err(meta_path, None, None, f"not valid JSON: {e}") from None
    if not isinstance(meta, dict):
        raise _err(meta_path, None, None, "the sidecar must be a JSON object")
    if meta.get("schema") != SCHEMA:
        raise _err(meta_path, None, None, f"schema: must be {SCHEMA!r}, got {meta.get('schema')!r}")
    if meta.get("kind") not in KINDS:
        raise _err(meta_path, None, None, f"kind: must be one of {', '.join(KINDS)}, got {meta.get('kind')!r}")
    ref = meta.get("vehicle")
    try:
        if isinstance(ref, str):
            vpath = (Path(meta_path).parent / ref)
            if not vpath.exists():
                raise _err(meta_path, None, None, f"vehicle: {ref!r} does not exist (relative to the sidecar)")
            vehicle = vtvl.load_vehicle_dict(vpath)
        elif isinstance(ref, dict):
            vehicle = vtvl.load_vehicle_dict(ref)
        else:
            raise _err(meta_path, None, None, "vehicle: must be a path (relative to the sidecar) or a vehicle object")
    except InputError as e:
        raise _err(meta_path, None, None, f"vehicle: {e}") from None
    if "initial_state" in meta and not isinstance(meta["initial_state"], dict):
        raise _err(meta_path, None, None, "initial_state: must be an object")
    return meta, vehicle


def _parse_csv(path: Path) -> tuple[pd.DataFrame, dict[str, np.ndarray]]:
    """Raw strings per column; returns (frame of strings, {})."""
    try:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False, na_filter=False, skipinitialspace=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as e:
        raise _err(path, None, None, f"cannot read the samples: {e}") from None
    return raw


def _to_numeric_csv(path: Path, raw: pd.DataFrame, known: list[str]) -> pd.DataFrame:
    out = pd.DataFrame(index=raw.index)
    for c in raw.columns:
        s = raw[c].astype(str).str.strip()
        if c not in known:
            num = pd.to_numeric(s.where(s != ""), errors="coerce")
            out[c] = num if num.notna().sum() == (s != "").sum() else raw[c]
            continue
        empty = s == ""
        num = pd.to_numeric(s.where(~empty), errors="coerce")
        bad = (~empty) & (num.isna() | ~np.isfinite(num.fillna(0.0).to_numpy(float)))
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            what = "NaN" if s.iloc[i].lower() in ("nan", "-nan", "+nan") else (
                "not finite" if s.iloc[i].lower().lstrip("+-") in ("inf", "infinity") else "not a number")
            raise _err(path, i + 1, c, f"{what} in a sampled cell ({s.iloc[i]!r}; an empty cell means not sampled)")
        out[c] = num.astype(float)
    return out


def _to_numeric_parquet(path: Path, known: list[str]) -> pd.DataFrame:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    try:
        table = pq.read_table(path)
    except Exception as e:  # noqa: BLE001 - pyarrow raises many kinds
        raise _err(path, None, None, f"cannot read the samples: {e}") from None
    out = {}
    for c in table.column_names:
        col = table.column(c)
        if c not in known:
            out[c] = col.to_pandas()
            continue
        try:
            f = pc.cast(col, "float64")
        except Exception:  # noqa: BLE001
            i = 0
            vals = col.to_pylist()
            for i, v in enumerate(vals):
                try:
                    if v is not None:
                        float(v)
                except (TypeError, ValueError):
                    break
            raise _err(path, i + 1, c, f"not a number in a sampled cell ({vals[i]!r})") from None
        arr = f.to_numpy(zero_copy_only=False)
        nulls = col.is_null().to_numpy(zero_copy_only=False)
        bad = ~nulls & ~np.isfinite(np.where(nulls, 0.0, arr))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise _err(path, i + 1, c, f"{'NaN' if np.isnan(arr[i]) else 'not finite'} in a sampled cell "
                                       "(a null cell means not sampled)")
        out[c] = np.where(nulls, np.nan, arr)
    return pd.DataFrame(out)


def validate_samples(path: Path, kind: str, df: pd.DataFrame) -> None:
    """Required columns, time strictly increasing and always sampled."""
    missing = [c for c in REQUIRED[kind] if c not in df.columns]
    if missing:
        raise _err(path, None, missing[0], f"missing required column for a {kind} log"
                   + (f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""))
    if len(df) < 2:
        raise _err(path, None, None, "fewer than two samples")
    t = df["time_s"].to_numpy(float)
    if np.isnan(t).any():
        i = int(np.flatnonzero(np.isnan(t))[0])
        raise _err(path, i + 1, "time_s", "time must be sampled in every row (empty cell)")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise _err(path, i + 1, "time_s", f"time not strictly increasing ({t[i]:.9g} s after {t[i - 1]:.9g} s)")
    for c in REQUIRED[kind]:
        if df[c].notna().sum() == 0:
            raise _err(path, None, c, "required column has no samples")
    for c in BINARY:
        if c in df.columns:
            v = df[c].to_numpy(float)
            bad = ~np.isnan(v) & (v != 0) & (v != 1)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise _err(path, i + 1, c, f"must be 0 or 1, got {v[i]:.9g}")


def read_log(path: Union[str, Path]) -> MeasuredLog:
    """Read and validate a measured log (NAME.csv / NAME.parquet / NAME.json / NAME)."""
    data_path, meta_path = _sidecar_paths(Path(path))
    if not meta_path.exists():
        raise _err(meta_path, None, None, "sidecar (NAME.json) not found")
    if not data_path.exists():
        raise _err(data_path, None, None, "samples (NAME.csv or NAME.parquet) not found")
    meta, vehicle = read_meta(meta_path)
    kind = meta["kind"]
    known = ALL_KNOWN
    if data_path.suffix == ".parquet":
        df = _to_numeric_parquet(data_path, known)
    else:
        df = _to_numeric_csv(data_path, _parse_csv(data_path), known)
    validate_samples(data_path, kind, df)
    extra = [c for c in df.columns if c not in known]
    return MeasuredLog(kind, df.reset_index(drop=True), meta, vehicle, data_path, meta_path, extra)


def write_log(name: Union[str, Path], kind: str, data: pd.DataFrame, vehicle, description: str = "",
              initial_state: dict | None = None, fmt: str = "csv", extra_meta: dict | None = None) -> tuple[Path, Path]:
    """Write NAME.csv (or .parquet) + NAME.json in the standard format.

    `vehicle` is a path (written relative to the sidecar) or a vehicle document (written inline).
    """
    name = Path(name)
    name.parent.mkdir(parents=True, exist_ok=True)
    cols = [c for c in REQUIRED[kind] + OPTIONAL[kind] if c in data.columns]
    cols += [c for c in data.columns if c not in ALL_KNOWN]
    df = data[cols]
    base = name.with_suffix("") if name.suffix in (".csv", ".parquet", ".json") else name
    data_path = base.with_name(base.name + (".parquet" if fmt == "parquet" else ".csv"))
    meta_path = base.with_name(base.name + ".json")
    if fmt == "parquet":
        df.to_parquet(data_path, index=False)
    else:
        df.to_csv(data_path, index=False, float_format="%.9g", na_rep="")
    if isinstance(vehicle, (str, Path)):
        import os
        vref = os.path.relpath(Path(vehicle).resolve(), meta_path.parent.resolve())
    else:
        vref = vehicle
    meta = {"schema": SCHEMA, "kind": kind, "vehicle": vref, "description": description}
    if initial_state is not None:
        meta["initial_state"] = initial_state
    if extra_meta:
        meta.update(extra_meta)
    meta_path.write_text(json.dumps(meta, indent=2))
    return data_path, meta_path


def noise_levels(vehicle: dict) -> dict[str, float]:
    """One-sample standard deviation of each measured channel from the vehicle's `sensors`."""
    s = vehicle.get("sensors", {})
    rate = float(s.get("imu_rate_hz", 200.0))
    gyro = float(s.get("gyro_noise_density_rad_s_sqrt_hz", 8.7e-5)) * math.sqrt(rate)
    acc = float(s.get("accel_noise_density_m_s2_sqrt_hz", 2e-3)) * math.sqrt(rate)
    enc = math.radians(float(s.get("gimbal_encoder_noise_deg", 0.05))) if "gimbal_encoder_noise_deg" in s \
        else float(s.get("gimbal_encoder_noise_rad", math.radians(0.05)))
    att = math.radians(float(s.get("attitude_noise_deg", 0.5))) if "attitude_noise_deg" in s \
        else float(s.get("attitude_noise_rad", math.radians(0.5)))
    out = {c: enc for c in MEAS_GIMBAL}
    out["meas_thrust_N"] = float(s.get("load_cell_noise_N", 0.2))
    out.update({c: gyro for c in GYRO})
    out.update({c: acc for c in ACCEL})
    out.update({f"att_{a}_rad": att for a in "xyz"})
    out.update({c: float(s.get("position_noise_m", 0.02)) for c in POS})
    out.update({c: float(s.get("velocity_noise_m_s", 0.05)) for c in VEL})
    out["gyro_bias_instability_rad_s"] = float(s.get("gyro_bias_instability_rad_s", 8.7e-5))
    return out
