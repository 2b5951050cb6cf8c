"""Render-farm jobs as the client hands them out: a preview sequence the server renders in the
background (proto/relit.proto, "Render-farm jobs"), its spec and its progress."""
import dataclasses
import os
from typing import TYPE_CHECKING, Any, Deque, FrozenSet, Iterator, NamedTuple, Optional, Tuple, Union

from . import relit_pb2 as pb

if TYPE_CHECKING:
    from .client import Client

PathLike = Union[str, "os.PathLike[str]"]

#: Job states: the names of the schema's JobState values (as ``ShadowInfo.state`` and
#: ``RelitError.code`` are the schema's names).
QUEUED = "JOB_QUEUED"
RUNNING = "JOB_RUNNING"
DONE = "JOB_DONE"
FAILED = "JOB_FAILED"
CANCELLED = "JOB_CANCELLED"

#: States after which a job changes no more (the server stops pushing its updates).
ENDED: FrozenSet[str] = frozenset({DONE, FAILED, CANCELLED})


def state_name(value: int) -> str:
    """The JobState name of a wire value (``2`` -> ``"JOB_DONE"``); unknown values read ``"JOB_STATE_<n>"``."""
    try:
        return pb.JobState.Name(value)
    except ValueError:
        return f"JOB_STATE_{value}"


@dataclasses.dataclass(frozen=True)
class JobSpec:
    """What a job renders (the schema's JobSpec). Paths are relative to the server's root.

    ``frames`` is farm syntax (``"1001-1100x2"``, ``"1,5,10-20"``: docs/sequences.md);
    ``cache`` and ``output`` may hold ``####`` / ``@@@@`` for the zero-padded frame number
    (``output`` must when there is more than one frame; ``.png`` or ``.exr``); ``rig`` is a
    rig file on the server (keyframed fields allowed: docs/rig.md "Animation"); ``exposure``
    in stops; ``skip_existing`` keeps outputs already there; ``name`` is free text for lists
    and logs; ``mapping`` a channel mapping for foreign caches (a preset name or a ``.map``
    file under the root); ``overwrite`` lets the job replace existing files that no relit job
    wrote (files a job wrote are replaced without it; files a session or job reads never are).
    """

    frames: str
    cache: str
    rig: str
    output: str
    exposure: float = 0.0
    no_shadows: bool = False
    skip_existing: bool = False
    name: str = ""
    mapping: str = ""
    overwrite: bool = False

    @classmethod
    def from_pb(cls, spec: "pb.JobSpec") -> "JobSpec":
        # The dataclass's fields are the message's, one for one.
        return cls(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(cls)})

    def to_pb(self) -> "pb.JobSpec":
        return pb.JobSpec(**dataclasses.asdict(self))


class JobOutput(NamedTuple):
    """One finished frame of a job: ``output`` is its file relative to the server's root;
    ``skipped``: it existed already and was kept (``skip_existing``)."""

    frame: int
    output: str
    skipped: bool


@dataclasses.dataclass(frozen=True)
class FarmTask:
    """One Slurm array task of a job sent to Slurm (a server started with ``--farm slurm``).

    ``state`` is Slurm's (``"PENDING"``, ``"RUNNING"``, ``"COMPLETED"``, ``"FAILED"``,
    ``"CANCELLED"``, ...) or ``"INCOMPLETE"`` (ended, or lost by Slurm, without all its frames);
    ``reason`` says why a pending task waits; ``error`` names a failed task's frame and file;
    ``log`` is its log file on the farm's shared storage.
    """

    task: int
    frames: str
    state: str
    reason: str
    frames_total: int
    frames_done: int
    error: str
    log: str


@dataclasses.dataclass(frozen=True)
class Job:
    """A job's state as the server last reported it (a snapshot: it does not update itself;
    ``Client.job``, ``watch_job`` and ``wait_job`` give newer ones).

    ``state`` is one of ``"JOB_QUEUED"``, ``"JOB_RUNNING"``, ``"JOB_DONE"``, ``"JOB_FAILED"``,
    ``"JOB_CANCELLED"`` (the constants ``relit.jobs.QUEUED`` ... ``CANCELLED``).
    ``frames_done`` counts frames rendered or skipped; ``outputs`` lists them in the order
    they finished; ``error`` says what failed (naming the frame and file) for a failed job;
    ``seconds`` is the rendering time so far; ``owner`` is the identity that submitted it (the
    name its token has in the server's token file; ``"local"`` on a server without tokens):
    only it, or an admin, may cancel the job. On a server started with ``--farm slurm``,
    ``slurm_job`` is the Slurm array job it was sent as and ``tasks`` its array tasks
    (``FarmTask``); elsewhere they are ``""`` and ``()``.
    """

    id: int
    name: str
    state: str
    frames_total: int
    frames_done: int
    outputs: Tuple[JobOutput, ...]
    error: str
    seconds: float
    spec: JobSpec
    owner: str
    slurm_job: str = ""
    tasks: Tuple[FarmTask, ...] = ()

    @classmethod
    def from_pb(cls, info: "pb.JobInfo") -> "Job":
        return cls(
            id=info.job,
            name=info.spec.name,
            state=state_name(info.state),
            frames_total=info.frames_total,
            frames_done=info.frames_done,
            outputs=tuple(JobOutput(o.frame, o.output, o.skipped) for o in info.outputs),
            error=info.error,
            seconds=info.seconds,
            spec=JobSpec.from_pb(info.spec),
            owner=info.owner,
            slurm_job=info.slurm_job,
            tasks=tuple(
                FarmTask(t.task, t.frames, t.state, t.reason, t.frames_total, t.frames_done, t.error, t.log)
                for t in info.tasks
            ),
        )

    @property
    def done(self) -> bool:
        """Whether the job finished every frame (``JOB_DONE``)."""
        return self.state == DONE

    @property
    def ended(self) -> bool:
        """Whether the job will change no more: done, failed or cancelled."""
        return self.state in ENDED


class JobWatch(Iterator[Job]):
    """The updates of one job, as ``Client.watch_job`` returns them: iterate for ``Job``
    snapshots, the first the job's state when the watch began; the iteration stops after the
    update in which the job has ended. A context manager: leaving the block (or ``close()``)
    before the job ends tells the server to stop pushing this job's updates."""

    def __init__(self, client: "Client", job: int, q: "Deque[Job]", deadline: Optional[float], timeout: Optional[float]) -> None:
        self.client = client
        self.job = job
        self._q = q
        self._deadline = deadline
        self._timeout = timeout
        self._ended = False
        self._closed = False

    def __iter__(self) -> "JobWatch":
        return self

    def __next__(self) -> Job:
        if self._ended or self._closed:
            raise StopIteration
        update = self.client._next_job_update(self.job, self._q, self._deadline, self._timeout)
        if update.ended:
            self._ended = True
            self.close()  # the server has stopped pushing: nothing to turn off
        return update

    def close(self) -> None:
        """Stops watching (idempotent). Updates not yet read are discarded."""
        self._stop(blocking=True)

    def _stop(self, blocking: bool) -> None:
        if self._closed:
            return
        self._closed = True
        self.client._unwatch_job(self.job, self._q, turn_off=not self._ended, blocking=blocking)

    def __enter__(self) -> "JobWatch":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self._stop(blocking=False)
        except Exception:
            pass  # the interpreter may be shutting down

    def __repr__(self) -> str:
        return f"<relit.JobWatch job {self.job}{' closed' if self._closed else ''}>"
