"""The run supervisor: a backend thread that starts queued runs and follows running ones.

Each tick (``settings.supervisor_interval_s``) it reads the state of every starting or running
run from its scheduler and records what changed, then starts queued runs while there is room.
A run is claimed for starting by a conditional UPDATE (queued → starting), so two backends, or a
tick racing a cancel, can never start it twice. After a backend restart the first tick adopts the
runs that are still alive and settles the ones that ended while it was down.
"""

import logging
import threading
from collections.abc import Mapping
from pathlib import Path

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session, sessionmaker

from backend.db.models import Run
from backend.db.session import rowcount
from backend.scheduler.base import JobState, Scheduler, SchedulerError
from backend.services.jobs import prepare_job
from backend.services.run_log import failure_reason
from backend.services.runs import add_event, transition
from backend.settings import Settings
from oni_core.run_layout import LOG_FILE

log = logging.getLogger("oni.supervisor")

ACTIVE = ("starting", "running")
FINAL_FROM_JOB = {"succeeded": "succeeded", "failed": "failed", "cancelled": "cancelled"}


class RunSupervisor:
    def __init__(
        self,
        session_factory: sessionmaker[Session],
        schedulers: Mapping[str, Scheduler],
        settings: Settings,
    ) -> None:
        self.session_factory = session_factory
        self.schedulers = schedulers
        self.settings = settings
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="oni-supervisor", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.tick()
            except Exception:  # one bad tick (a database blip) must not end supervision
                log.exception("supervisor tick failed; retrying")
            self._stop.wait(self.settings.supervisor_interval_s)

    def tick(self) -> None:
        with self.session_factory() as session:
            for run in session.scalars(select(Run).where(Run.status.in_(ACTIVE))):
                self._follow(session, run)
                session.commit()
            self._start_queued(session)

    def _follow(self, session: Session, run: Run) -> None:
        scheduler = self.schedulers.get(run.scheduler)
        if scheduler is None:
            return  # e.g. a Slurm run on a backend started without Slurm: leave it be
        run_dir = Path(run.run_dir or ".")
        if run.scheduler_id is None:
            # Claimed but never submitted, or submitted by a backend that died before saving the
            # id: look for the job by name before deciding it does not exist.
            found = scheduler.find(run.id, run_dir)
            if found is None:
                transition(session, run, "queued", "start was interrupted; queued again")
                return
            run.scheduler_id = found
            add_event(session, run, "adopted", f"found job {found} after a restart")
        try:
            state = scheduler.state(run.scheduler_id, run_dir)
        except SchedulerError as err:
            log.warning("run %s: cannot read its state: %s", run.id, err)
            return
        self._apply(session, run, state)

    def _apply(self, session: Session, run: Run, state: JobState) -> None:
        restarts = run.config.get("_restarts", 0)
        if state.restarts > restarts:
            run.config = {**run.config, "_restarts": state.restarts}
            add_event(session, run, "requeued", "the scheduler requeued the job; it resumes "
                      "from its checkpoint", restarts=state.restarts)  # fmt: skip
        waiting = state.reason if state.status == "pending" else None
        if waiting and waiting != run.config.get("_waiting"):
            # Slurm's reason a job waits (Resources, Priority, QOSMaxJobsPerUserLimit...): said
            # once per change, so a queue that does not move is one event, not one per tick.
            run.config = {**run.config, "_waiting": waiting}
            add_event(session, run, "waiting", f"{run.scheduler} job pending: {waiting}",
                      reason=waiting)  # fmt: skip
        if state.status == "running" and run.status == "starting":
            transition(session, run, "running", "the job is running")
        elif state.status in FINAL_FROM_JOB:
            run.exit_code = state.exit_code
            run.exit_reason = state.reason
            if state.status == "failed":
                run.exit_reason = failure_reason(state.reason, Path(run.run_dir or ".") / LOG_FILE)
            transition(session, run, FINAL_FROM_JOB[state.status], run.exit_reason or "")
        elif state.status == "unknown":
            run.exit_reason = state.reason or "the scheduler no longer knows the job"
            transition(session, run, "failed", run.exit_reason)

    def _start_queued(self, session: Session) -> None:
        active_local = session.scalar(
            select(func.count()).where(Run.status.in_(ACTIVE), Run.scheduler == "local")
        )
        room = self.settings.max_local_runs - (active_local or 0)
        queued = session.scalars(select(Run.id).where(Run.status == "queued").order_by(Run.id))
        for run_id in list(queued):
            run = session.get(Run, run_id)
            if run is None or run.scheduler not in self.schedulers:
                continue
            if run.scheduler == "local":
                if room <= 0:
                    continue
                room -= 1
            self._start(session, run)

    def _start(self, session: Session, run: Run) -> None:
        claimed = rowcount(
            session.execute(
                update(Run)
                .where(Run.id == run.id, Run.status == "queued")
                .values(status="starting")
            )
        )
        if claimed != 1:
            session.rollback()
            return
        session.refresh(run)
        add_event(session, run, "status", "queued → starting", previous="queued", status="starting")
        scheduler = self.schedulers[run.scheduler]
        try:
            job = prepare_job(session, run, self.settings)
            run.script = scheduler.script(job)
            session.commit()  # claimed with its token before the job can exist
            scheduler_id = scheduler.submit(job)
        except (SchedulerError, OSError) as err:
            run.exit_reason = f"could not start: {err}"
            transition(session, run, "failed", run.exit_reason)
            session.commit()
            return
        # A cancel request may have landed while the job was being submitted.
        saved = rowcount(
            session.execute(
                update(Run).where(Run.id == run.id, Run.status == "starting")
                .values(scheduler_id=scheduler_id)
            )
        )  # fmt: skip
        session.refresh(run)
        add_event(session, run, "submitted", f"{run.scheduler} job {scheduler_id}")
        if not saved:
            run.scheduler_id = scheduler_id
            scheduler.cancel(scheduler_id)
        session.commit()
