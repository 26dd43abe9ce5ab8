"""The plan-inputs record: everything ``uav-cell-replay --check`` needs to re-plan one recorded plan.

A plan's record is a flat map of values (:meth:`PlanInputs.to_values`, recorded as one parameter
snapshot on ``/uav_cell_planner/plan_inputs``, see :mod:`.topics`); the layouts it was made from are
named by the sha256 of their CDR bytes (:func:`layout_digest`), so a reader finds them among the
recorded ``/ue_layout``, ``/mbs_layout`` or ``/ue_state`` messages.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..core import Mission, Plan

#: Prefix of the Mission fields in a plan-inputs record (``mission.duration`` ...).
MISSION_PREFIX = "mission."


def layout_digest(data: bytes) -> str:
    """sha256 (hex) of a layout message's CDR bytes: how a plan names the layouts it used."""
    return hashlib.sha256(bytes(data)).hexdigest()


def remainder_fields(plan: Plan, continues: int) -> dict[str, Any]:
    """The PlanInputs fields of a rest replanned in flight (none for a plan from step 0)."""
    step = int(getattr(plan, "from_step", 0))
    if step <= 0:
        return {}
    return {"continues": int(continues), "from_step": step, "from_cell": tuple(int(v) for v in plan.cells[0]),
            "start_xy": tuple(float(v) for v in plan.start_xy),  # type: ignore[attr-defined]  # a RemainderPlan
            "start_velocity": tuple(float(v) for v in plan.start_velocity_mps)}  # type: ignore[attr-defined]


@dataclass(frozen=True)
class PlanInputs:
    """Everything ``--check`` needs to re-plan one recorded plan."""

    index: int
    mission: Mission
    objective: str
    smoothing: str
    output_period_s: float
    frame_id: str
    mission_start_ns: int
    ue_layout_sha256: str
    mbs_layout_sha256: str
    objective_value: float = float("nan")
    capacity: float = float("nan")
    outage: float = float("nan")
    plan_seconds: float = float("nan")
    #: A rest replanned in flight (``from_step`` > 0): the number of the plan whose flight it
    #: continues, and the committed state it starts from (cell ``(ix, iy)``, position m, velocity m/s).
    continues: int = 0
    from_step: int = 0
    from_cell: tuple[int, ...] = ()
    start_xy: tuple[float, ...] = ()
    start_velocity: tuple[float, ...] = ()
    #: The plan's UEs came from this ``/ue_state`` cloud (sha256 of its CDR bytes; then
    #: ``ue_layout_sha256`` is empty); the positions hold at stamp - ``mission_start_ns``.
    ue_state_sha256: str = ""
    #: Steps per UE-position snapshot of the moving UEs' rewards (:attr:`~..core.Plan.period_steps`).
    ue_snapshot_steps: int = 1
    #: Grid cells between the knots of those rewards (:attr:`~..core.Plan.cell_stride`).
    ue_cell_stride: int = 1

    def to_values(self) -> dict[str, Any]:
        """Flat parameter values of the record."""
        values: dict[str, Any] = {
            f"{MISSION_PREFIX}{k}": ([float(x) for x in v] if isinstance(v, list) else float(v))
            for k, v in self.mission.to_dict().items()
        }
        values.update(
            plan_index=int(self.index), objective=self.objective, smoothing=self.smoothing,
            output_period_s=float(self.output_period_s), frame_id=self.frame_id,
            mission_start_ns=int(self.mission_start_ns), ue_layout_sha256=self.ue_layout_sha256,
            mbs_layout_sha256=self.mbs_layout_sha256,
        )
        if self.ue_state_sha256:  # only for plans from a ue_state cloud: other records are unchanged
            values["ue_state_sha256"] = self.ue_state_sha256
        if self.ue_snapshot_steps != 1:  # only for approximate moving-UE rewards: other records are unchanged
            values["ue_snapshot_steps"] = int(self.ue_snapshot_steps)
        if self.ue_cell_stride != 1:
            values["ue_cell_stride"] = int(self.ue_cell_stride)
        for key in ("objective_value", "capacity", "outage", "plan_seconds"):
            value = float(getattr(self, key))
            if np.isfinite(value):
                values[f"result.{key}"] = value
        if self.from_step > 0:  # only for rests replanned in flight: first plans' records are unchanged
            values.update({"remainder.continues": int(self.continues), "remainder.from_step": int(self.from_step),
                           "remainder.from_cell": [int(v) for v in self.from_cell],
                           "remainder.start_xy": [float(v) for v in self.start_xy],
                           "remainder.start_velocity": [float(v) for v in self.start_velocity]})
        return values

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> "PlanInputs":
        """Rebuild from :meth:`to_values` output; raise ``KeyError``/``ScenarioError`` if incomplete/invalid."""
        fields = {k[len(MISSION_PREFIX):]: v for k, v in values.items() if k.startswith(MISSION_PREFIX)}
        for key in ("area", "start", "goal"):
            if key in fields:
                fields[key] = tuple(fields[key])
        return cls(
            index=int(values["plan_index"]),
            mission=Mission(**fields),
            objective=str(values["objective"]),
            smoothing=str(values["smoothing"]),
            output_period_s=float(values["output_period_s"]),
            frame_id=str(values["frame_id"]),
            mission_start_ns=int(values["mission_start_ns"]),
            ue_layout_sha256=str(values["ue_layout_sha256"]),
            mbs_layout_sha256=str(values["mbs_layout_sha256"]),
            **{k: float(values.get(f"result.{k}", float("nan")))
               for k in ("objective_value", "capacity", "outage", "plan_seconds")},
            continues=int(values.get("remainder.continues", 0)), from_step=int(values.get("remainder.from_step", 0)),
            from_cell=tuple(int(v) for v in values.get("remainder.from_cell", ())),
            start_xy=tuple(float(v) for v in values.get("remainder.start_xy", ())),
            start_velocity=tuple(float(v) for v in values.get("remainder.start_velocity", ())),
            ue_state_sha256=str(values.get("ue_state_sha256", "")),
            ue_snapshot_steps=int(values.get("ue_snapshot_steps", 1)),
            ue_cell_stride=int(values.get("ue_cell_stride", 1)),
        )
