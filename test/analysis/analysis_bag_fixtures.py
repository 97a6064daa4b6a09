"""Small twin-like bags for the analysis tests, written with the project's BagWriter."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crossover_twin.analysis.runlog import degradation_message, report_message
from crossover_twin.io.bags import BagWriter, typestore
from crossover_twin.nodes import topics as T
from crossover_twin.nodes.qos import BULK, EVENTS, STATE, to_bag_qos

PKG = "crossover_twin_msgs/msg/"
T0 = 1_700_000_000 * 1_000_000_000

REPORT = {
    "steps": [
        {"name": "baseline trackbed", "mean_abs_error_pct": 20.0, "rms_error_mm": 0.3, "n_full_solves": 5},
        {"name": "+void down 45 6ft", "mean_abs_error_pct": 8.0, "rms_error_mm": 0.12, "n_full_solves": 3,
         "effects_added": [{"effect": "void", "line": "down", "bearers": [45], "side": "6ft",
                            "params": {"gap_m": 2e-3}}],
         "degradation": {"voids": [{"line": "down", "bearer": 45, "side": "6ft", "gap_mm": 2.0}],
                         "trackbed": [{"line": "down", "bearer": 44, "side": "cess", "k_kN_per_mm": 30.0}]}},
    ],
    "diagnosis": [],
    "final": {"mean_abs_error_pct": 8.0},
}

#: peak movement [m] of each seat of the synthetic BearerMotion (line, bearer, side) -> peak
PEAKS = {("down", 45, "cess"): 1.0e-3, ("down", 45, "6ft"): 1.6e-3, ("up", 45, "cess"): 0.7e-3}


def _stamp(t_ns: int) -> object:
    ts = typestore().types
    return ts["std_msgs/msg/Header"](
        stamp=ts["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="site")


def write_twin_bag(path: Path, n_passages: int = 2) -> Path:
    """TrainPassage + BearerMotion per passage (static sag 0.5 mm, then a bump of PEAKS), one
    DegradationState and the run-log reports."""
    ts = typestore().types
    with BagWriter(path, custom_data={"producer": "test"}) as w:
        w.add_topic(T.TRAIN_PASSAGE, PKG + "TrainPassage", [to_bag_qos(EVENTS)])
        w.add_topic(T.BEARER_MOTION, PKG + "BearerMotion", [to_bag_qos(BULK)])
        w.add_topic(T.DEGRADATION, PKG + "DegradationState", [to_bag_qos(STATE)])
        w.add_topic(T.CALIBRATION_REPORT, PKG + "CalibrationReport", [to_bag_qos(STATE)])
        w.write(T.DEGRADATION, T0, degradation_message({}, 0, T0, source="config"))
        keys = list(PEAKS)
        ns = 200
        bump = np.sin(np.linspace(0, np.pi, ns)) ** 2
        for p in range(n_passages):
            t = T0 + (p + 1) * 10 * 10**9
            w.write(T.TRAIN_PASSAGE, t, ts[PKG + "TrainPassage"](
                header=_stamp(t), passage_id=p + 1, consist="manchester", speed_m_per_s=40.0 + 5 * p,
                direction=1, line="down", axle_loads_n=np.zeros(0)))
            disp = 0.5e-3 + np.outer(bump, [PEAKS[k] * (1 + 0.1 * p) for k in keys])
            w.write(T.BEARER_MOTION, t + 10**9, ts[PKG + "BearerMotion"](
                header=_stamp(t), passage_id=p + 1, degradation_revision=0, t0_s=0.0, dt_s=5e-4,
                n_steps=ns, n_seats=len(keys), line=[k[0] for k in keys],
                bearer=np.array([k[1] for k in keys], dtype=np.int32), side=[k[2] for k in keys],
                lateral_offset_m=np.zeros(len(keys)), displacement_m=disp.ravel(),
                sensor_id=[], sensor_displacement_m=np.zeros(0)))
        t = T0 + 40 * 10**9
        w.write(T.DEGRADATION, t, degradation_message(REPORT["steps"][1]["degradation"], 1, t))
        for i in range(len(REPORT["steps"])):
            w.write(T.CALIBRATION_REPORT, t + i * 10**9, report_message(REPORT, i + 1, 1, t + i * 10**9))
    return path
