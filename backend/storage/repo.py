"""Storage operations. Each public function is one transaction, so a crash (even kill -9)
leaves either all of a point's readings and result, or none of them."""

from __future__ import annotations

import hashlib
import json
import secrets
from datetime import UTC, datetime

from sqlalchemy import delete, func, select
from sqlalchemy.orm import sessionmaker

from api_schema.jobs import ACTIVE_STATES, GridPoint, JobCreate, JobPublic, PointPublic, Prompt
from backend.jobs.grids import grid_points
from backend.storage.models import AssetRow, DocumentRow, JobRow, PointRow, ReadingRow, TokenRow

TOKEN_ROLES = ("viewer", "operator", "admin")  # each can do what the ones before it can


class NotFound(LookupError):
    pass


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _job_points(spec: JobCreate):
    if spec.grid is not None:
        return grid_points(spec.grid)
    if spec.point is not None:
        return [spec.point]
    if spec.feet:  # live jobs: one point per foot, labelled as the foot
        return [GridPoint(x_mm=f.x_mm, y_mm=f.y_mm, label=f.label) for f in spec.feet]
    return []


class Repo:
    def __init__(self, sessions: sessionmaker):
        self.sessions = sessions

    # ---- jobs ---------------------------------------------------------------------------
    def create_job(self, spec: JobCreate) -> int:
        with self.sessions.begin() as s:
            now = _now()
            if spec.asset_id is not None and s.get(AssetRow, spec.asset_id) is None:
                raise NotFound(f"asset {spec.asset_id} does not exist (asset_id)")
            job = JobRow(kind=spec.kind, state="queued", device=spec.device, spec_json=spec.model_dump_json(),
                         created_at=now, updated_at=now, asset_id=spec.asset_id)
            s.add(job)
            s.flush()
            for i, p in enumerate(_job_points(spec)):
                s.add(PointRow(job_id=job.id, index=i, x_mm=p.x_mm, y_mm=p.y_mm, label=p.label))
            return job.id

    def _job_row(self, s, job_id: int) -> JobRow:
        row = s.get(JobRow, job_id)
        if row is None:
            raise NotFound(f"job {job_id} does not exist")
        return row

    def job(self, job_id: int) -> JobPublic:
        with self.sessions() as s:
            return self._public(s, self._job_row(s, job_id))

    def _public(self, s, row: JobRow) -> JobPublic:
        total = s.scalar(select(func.count()).where(PointRow.job_id == row.id)) or 0
        done = s.scalar(select(func.count()).where(PointRow.job_id == row.id, PointRow.state == "measured")) or 0
        return JobPublic(id=row.id, kind=row.kind, state=row.state, device=row.device, created_at=row.created_at,
                         updated_at=row.updated_at, points_total=total, points_done=done,
                         current_point=row.current_point,
                         prompt=Prompt.model_validate_json(row.prompt_json) if row.prompt_json else None,
                         error=row.error, result=json.loads(row.result_json) if row.result_json else None,
                         spec=JobCreate.model_validate_json(row.spec_json))

    def jobs(self, limit: int = 100, offset: int = 0) -> list[JobPublic]:
        with self.sessions() as s:
            rows = s.scalars(select(JobRow).order_by(JobRow.id.desc()).limit(limit).offset(offset)).all()
            return [self._public(s, r) for r in rows]

    def count_jobs(self) -> int:
        with self.sessions() as s:
            return s.scalar(select(func.count()).select_from(JobRow)) or 0

    def active_jobs(self) -> list[JobPublic]:
        with self.sessions() as s:
            rows = s.scalars(select(JobRow).where(JobRow.state.in_(ACTIVE_STATES)).order_by(JobRow.id)).all()
            return [self._public(s, r) for r in rows]

    def update_job(self, job_id: int, **fields) -> None:
        with self.sessions.begin() as s:
            row = self._job_row(s, job_id)
            if "prompt" in fields:
                p = fields.pop("prompt")
                row.prompt_json = p.model_dump_json() if p is not None else None
            if "result" in fields:
                row.result_json = json.dumps(fields.pop("result"))
            for k, v in fields.items():
                setattr(row, k, v)
            row.updated_at = _now()

    def merge_result(self, job_id: int, values: dict) -> None:
        with self.sessions.begin() as s:
            row = self._job_row(s, job_id)
            current = json.loads(row.result_json) if row.result_json else {}
            current.update(values)
            row.result_json = json.dumps(current)
            row.updated_at = _now()

    def result(self, job_id: int) -> dict | None:
        with self.sessions() as s:
            row = self._job_row(s, job_id)
            return json.loads(row.result_json) if row.result_json else None

    # ---- points and readings ----------------------------------------------------------------
    def points(self, job_id: int) -> list[PointPublic]:
        with self.sessions() as s:
            self._job_row(s, job_id)
            rows = s.scalars(select(PointRow).where(PointRow.job_id == job_id).order_by(PointRow.index)).all()
            return [PointPublic(index=r.index, x_mm=r.x_mm, y_mm=r.y_mm, label=r.label, state=r.state,
                                sequence=r.sequence,
                                height_mm=r.height_mm, spread_mm=r.spread_mm,
                                centring_residual_mm=r.centring_residual_mm, distance_m=r.distance_m,
                                bearing_rad=r.bearing_rad, attempts=r.attempts, n_readings=r.n_readings,
                                failure_reason=r.failure_reason)
                    for r in rows]

    def record_point(self, job_id: int, index: int, *, state: str, readings: list[tuple[float, float, float]],
                     documents: list[tuple[str, dict]], attempts: int, **values) -> None:
        """Replace the point's result, readings and documents in one transaction (idempotent)."""
        with self.sessions.begin() as s:
            row = s.scalar(select(PointRow).where(PointRow.job_id == job_id, PointRow.index == index))
            if row is None:
                raise NotFound(f"job {job_id} has no point {index}")
            s.execute(delete(ReadingRow).where(ReadingRow.job_id == job_id, ReadingRow.point_index == index))
            s.execute(delete(DocumentRow).where(DocumentRow.job_id == job_id, DocumentRow.point_index == index))
            for t_s, h_mm, v_mm in readings:
                s.add(ReadingRow(job_id=job_id, point_index=index, attempt=attempts, t_s=t_s, h_mm=h_mm, v_mm=v_mm))
            for kind, body in documents:
                s.add(DocumentRow(job_id=job_id, point_index=index, kind=kind, body_json=json.dumps(body)))
            seq = s.scalar(select(func.max(PointRow.sequence)).where(PointRow.job_id == job_id))
            row.sequence = (seq or 0) + 1
            row.state, row.attempts, row.n_readings = state, attempts, len(readings)
            for k, v in values.items():
                setattr(row, k, v)
            job = self._job_row(s, job_id)
            job.updated_at = _now()

    def readings(self, job_id: int, point_index: int | None = None) -> list[dict]:
        with self.sessions() as s:
            q = select(ReadingRow).where(ReadingRow.job_id == job_id)
            if point_index is not None:
                q = q.where(ReadingRow.point_index == point_index)
            return [{"point_index": r.point_index, "attempt": r.attempt, "t_s": r.t_s, "h_mm": r.h_mm,
                     "v_mm": r.v_mm} for r in s.scalars(q.order_by(ReadingRow.id)).all()]

    def documents(self, job_id: int, point_index: int | None = None) -> list[dict]:
        with self.sessions() as s:
            q = select(DocumentRow).where(DocumentRow.job_id == job_id)
            if point_index is not None:
                q = q.where(DocumentRow.point_index == point_index)
            return [{"kind": r.kind, "point_index": r.point_index, **json.loads(r.body_json)}
                    for r in s.scalars(q.order_by(DocumentRow.id)).all()]

    # ---- tokens -------------------------------------------------------------------------------
    def create_token(self, name: str, role: str = "operator") -> str:
        if role not in TOKEN_ROLES:
            raise ValueError(f"unknown role {role!r}: one of {', '.join(TOKEN_ROLES)}")
        token = secrets.token_urlsafe(32)
        while token.startswith("-"):  # one in 64 would read as an option after `--token` on a command line
            token = secrets.token_urlsafe(32)
        with self.sessions.begin() as s:
            s.add(TokenRow(name=name, token_sha256=hashlib.sha256(token.encode()).hexdigest(), created_at=_now(),
                           role=role))
        return token

    def token_id(self, token: str) -> int | None:
        digest = hashlib.sha256(token.encode()).hexdigest()
        with self.sessions() as s:
            return s.scalar(select(TokenRow.id).where(TokenRow.token_sha256 == digest))

    def tokens(self) -> list[dict]:
        """Every token's id, name, role and creation time (never the hash)."""
        with self.sessions() as s:
            return [{"id": r.id, "name": r.name, "role": r.role or "operator", "created_at": r.created_at}
                    for r in s.scalars(select(TokenRow).order_by(TokenRow.id)).all()]

    def revoke_token(self, token_id: int) -> bool:
        with self.sessions.begin() as s:
            return s.execute(delete(TokenRow).where(TokenRow.id == token_id)).rowcount > 0

    def token_role(self, token: str) -> str | None:
        """The role of a bearer token (a token from before roles counts as operator), None if unknown."""
        digest = hashlib.sha256(token.encode()).hexdigest()
        with self.sessions() as s:
            row = s.execute(select(TokenRow.id, TokenRow.role).where(TokenRow.token_sha256 == digest)).first()
        if row is None:
            return None
        return row.role or "operator"

    def token_valid(self, token: str) -> bool:
        digest = hashlib.sha256(token.encode()).hexdigest()
        with self.sessions() as s:
            return s.scalar(select(TokenRow.id).where(TokenRow.token_sha256 == digest)) is not None
