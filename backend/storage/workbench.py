"""Storage of the flatness workbench (issue 14): evaluations kept with their job, assets and the jobs
that measured them. Each public function is one transaction, as in repo.py."""

from __future__ import annotations

import json
from datetime import UTC, datetime

from sqlalchemy import func, select
from sqlalchemy.orm import sessionmaker

from backend.storage.models import AssetRow, EvaluationRow, JobRow
from backend.storage.repo import NotFound


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


class Workbench:
    def __init__(self, sessions: sessionmaker):
        self.sessions = sessions

    # ---- evaluations --------------------------------------------------------------------------
    def add_evaluation(self, job_id: int, request: dict, result: dict) -> dict:
        with self.sessions.begin() as s:
            if s.get(JobRow, job_id) is None:
                raise NotFound(f"job {job_id} does not exist")
            row = EvaluationRow(job_id=job_id, created_at=_now(), request_json=json.dumps(request),
                                result_json=json.dumps(result))
            s.add(row)
            s.flush()
            return self._evaluation(row)

    @staticmethod
    def _evaluation(row: EvaluationRow) -> dict:
        return {"evaluation_id": row.id, "job_id": row.job_id, "created_at": row.created_at,
                "request": json.loads(row.request_json), **json.loads(row.result_json)}

    def evaluations(self, job_id: int) -> list[dict]:
        with self.sessions() as s:
            if s.get(JobRow, job_id) is None:
                raise NotFound(f"job {job_id} does not exist")
            rows = s.scalars(select(EvaluationRow).where(EvaluationRow.job_id == job_id)
                             .order_by(EvaluationRow.id)).all()
            return [self._evaluation(r) for r in rows]

    # ---- assets -------------------------------------------------------------------------------
    def create_asset(self, name: str, description: str) -> int:
        with self.sessions.begin() as s:
            row = AssetRow(name=name, description=description, created_at=_now())
            s.add(row)
            s.flush()
            return row.id

    def asset(self, asset_id: int) -> dict:
        with self.sessions() as s:
            row = s.get(AssetRow, asset_id)
            if row is None:
                raise NotFound(f"asset {asset_id} does not exist")
            return {"id": row.id, "name": row.name, "description": row.description, "created_at": row.created_at}

    def assets(self, limit: int = 100, offset: int = 0) -> tuple[list[dict], int]:
        with self.sessions() as s:
            rows = s.scalars(select(AssetRow).order_by(AssetRow.id).limit(limit).offset(offset)).all()
            count = s.scalar(select(func.count()).select_from(AssetRow)) or 0
            return [{"id": r.id, "name": r.name, "description": r.description, "created_at": r.created_at}
                    for r in rows], count

    def asset_job_ids(self, asset_id: int) -> list[int]:
        """The asset's jobs, oldest first."""
        with self.sessions() as s:
            return list(s.scalars(select(JobRow.id).where(JobRow.asset_id == asset_id).order_by(JobRow.id)).all())
