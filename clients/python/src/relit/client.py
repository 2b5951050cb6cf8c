"""One connection to a relit server: the handshake, then requests and their replies.

A reader thread takes every frame off the socket and routes it by request id: a reply goes to
the call waiting on that id; a pushed frame (request id 0, from a subscription) goes to its
session's buffer; a pushed JobInfo (request id 0, from ``watch_job``) goes to the buffers of
that job's watchers; an error with request id 0 answers a streamed request (a delta sent
without asking for an Ack) and is raised by the next call that waits for a reply. So a pushed
frame or job update that arrives while a call waits is kept, never taken for the reply.
"""
import collections
import contextlib
import itertools
import logging
import os
import socket
import threading
import time
from typing import Any, Callable, ContextManager, Deque, Dict, List, NamedTuple, Optional, Union

from . import relit_pb2 as pb
from .errors import CONNECTION, TIMEOUT, RelitError, from_error
from .frame import Frame
from .framing import DEFAULT_MAX_FRAME, encode_frame, read_frame
from .jobs import Job, JobSpec, JobWatch, PathLike
from .session import Session

log = logging.getLogger("relit")

#: The protocol version this client speaks (Hello.protocol_version).
PROTOCOL_VERSION = 1

#: Pushed frames a session keeps until they are read, unless ``subscribe(buffer=...)`` says otherwise.
DEFAULT_PUSH_BUFFER = 64

#: Unread job updates each ``watch_job`` keeps; beyond that the oldest are dropped (each update
#: is the job's whole state, so the newest is what matters; the server drops lagging ones too).
JOB_UPDATE_BUFFER = 256

# Errors after which the server closes the connection (proto/README.md): when the socket then
# ends, this is why.
_CLOSING_CODES = frozenset({"BAD_FRAME", "TOO_LARGE", "VERSION", "AUTH", "BUSY", "UNEXPECTED"})

Timeout = Optional[float]
_DEFAULT = object()  # "the client's timeout" (None means "wait for ever")


def _remaining(deadline: float, cap: Timeout = None) -> float:
    """Seconds left until ``deadline`` (time.monotonic), at least 0, at most ``cap`` if given."""
    left = max(0.0, deadline - time.monotonic())
    return left if cap is None else min(left, cap)


class CacheEntry(NamedTuple):
    """A folder or an EXR file under the server's root (:meth:`Client.list_caches`)."""

    path: str  #: relative to the root: what :meth:`Client.open` takes
    folder: bool
    width: int  #: 0 for a folder or a file that is not a cache
    height: int
    fragments: int  #: fragments beyond each pixel's first surface (0: a flat cache)
    error: str  #: why an EXR file is not a cache ("" for a cache)
    bytes: int

    @property
    def is_cache(self) -> bool:
        return not self.folder and not self.error


class ServerInfo(NamedTuple):
    """The server's HelloReply."""

    protocol_version: int
    server: str
    device: str


def _open_socket(address: str, timeout: Timeout) -> socket.socket:
    if address.startswith("unix:"):
        path = address[len("unix:") :]
        if not path:
            raise ValueError(f"address {address!r}: unix:PATH needs a path")
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(timeout)
        try:
            sock.connect(path)
        except OSError as e:
            sock.close()
            raise RelitError(CONNECTION, f"connecting to {address}: {e}") from None
        return sock
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"address {address!r}: expected HOST:PORT or unix:PATH")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host  # [::1]:7878
    try:
        sock = socket.create_connection((host, int(port)), timeout=timeout)
    except OSError as e:
        raise RelitError(CONNECTION, f"connecting to {address}: {e}") from None
    # One write per frame and no Nagle: a frame's reply is not held back by a delayed ACK.
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


def connect(
    address: str,
    token: Optional[str] = None,
    client: str = "relit-python",
    timeout: Timeout = 30.0,
    max_frame: int = DEFAULT_MAX_FRAME,
) -> "Client":
    """Connects to a relit server and says Hello.

    ``address`` is ``"host:port"`` or ``"unix:/path/to/socket"``. ``token`` is the token of
    your identity on the server (its ``--token``, ``RELIT_TOKEN`` or a line of its
    ``--token-file``); left out, the ``RELIT_TOKEN`` environment variable gives it, so it need
    not appear in scripts or on command lines. ``client`` is free text for the server's
    logs. ``timeout`` (seconds, None: no limit) bounds the connect and, by default, every wait
    for a reply. ``max_frame`` is the largest frame (bytes) the client accepts from the server.
    Raises RelitError: ``VERSION`` or ``AUTH`` from the server, ``CONNECTION`` if it cannot
    connect.
    """
    sock = _open_socket(address, timeout)
    sock.settimeout(None)  # the reader blocks; waits for replies are timed instead
    c = Client(sock, address=address, timeout=timeout, max_frame=max_frame)
    try:
        if token is None:
            token = os.environ.get("RELIT_TOKEN", "")
        reply = c.call("hello", pb.Hello(protocol_version=PROTOCOL_VERSION, client=client, token=token))
    except BaseException:
        c.close()
        raise
    c.server_info = ServerInfo(reply.protocol_version, reply.server, reply.device)
    return c


class Client:
    """A connection to a relit server (make one with ``relit.connect``).

    A context manager: leaving the ``with`` block closes the connection, which ends its
    sessions on the server. Methods may be called from several threads.
    """

    server_info: ServerInfo
    """Protocol version, server name and version, and render device, from the server's HelloReply."""

    def __init__(self, sock: socket.socket, address: str, timeout: Timeout, max_frame: int) -> None:
        self.address = address
        self.timeout = timeout
        self.max_frame = max_frame
        self._sock = sock
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._ids = itertools.count(1)
        self._waiting: Dict[int, Optional[pb.Envelope]] = {}
        self._pushed: Dict[int, Deque[Frame]] = {}
        self._dropped: Dict[int, int] = {}
        self._job_watchers: Dict[int, List[Deque[Job]]] = {}
        # Held while a WatchJob is sent, so that one watcher turning a job's updates off cannot
        # pass another's turning them on (see _unwatch_job).
        self._watch_lock = threading.Lock()
        self._stream_errors: Deque[RelitError] = collections.deque()
        self._closed: Optional[RelitError] = None
        self._reader = threading.Thread(target=self._read_loop, name=f"relit-reader {address}", daemon=True)
        self._reader.start()

    # -- context manager -------------------------------------------------------------------

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return f"<relit.Client {self.address} {state}>"

    @property
    def closed(self) -> bool:
        """Whether the connection has ended (closed by either side, or broken)."""
        with self._cond:
            return self._closed is not None

    def wait_closed(self, timeout: Timeout = None) -> Optional[RelitError]:
        """Waits up to ``timeout`` seconds (None: for ever) for the connection to end; returns
        why it ended (a RelitError whose code is the server's reason, e.g. ``BAD_FRAME``, or
        ``CONNECTION``), or None if it is still open."""
        with self._cond:
            self._cond.wait_for(lambda: self._closed is not None, timeout)
            return None if self._closed is None else self._closed_error()

    def close(self) -> None:
        """Closes the connection (the server then ends this connection's sessions). Idempotent."""
        with self._cond:
            if self._closed is None:
                self._closed = RelitError(CONNECTION, "the client closed this connection")
            self._cond.notify_all()
        try:
            self._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass  # already disconnected
        if self._reader is not threading.current_thread():
            self._reader.join(timeout=5.0)
        self._sock.close()

    # -- sessions ---------------------------------------------------------------------------

    def open(
        self,
        cache: str,
        mapping: str = "",
        shadow_geometry: str = "",
        no_shadows: bool = False,
        frame_budget_ms: Optional[float] = None,
    ) -> Session:
        """Opens a session on ``cache`` (a path under the server's root).

        ``mapping`` names a channel mapping preset or .map file for foreign caches;
        ``shadow_geometry`` is ``""`` (the scene the cache records), ``"demo"`` or a glTF file
        under the root; ``no_shadows`` skips loading shadow geometry. ``frame_budget_ms``: while
        a light moves, frames that would take longer render it at reduced resolution (the
        frame's ``reduced`` says so); ``None`` takes the server's (``relit serve
        --frame-budget-ms``), ``0`` turns it off. Raises RelitError (``PATH``: outside the root
        or missing; ``BAD_INPUT``: not a usable cache, or a budget that is not 0 to 10000 ms).
        """
        msg = pb.OpenSession(cache=os.fspath(cache), mapping=mapping, shadow_geometry=shadow_geometry, no_shadows=no_shadows)
        if frame_budget_ms is not None:
            msg.frame_budget_ms = float(frame_budget_ms)
        opened = self.call("open_session", msg)
        return Session(self, opened)

    def list_caches(self, dir: str = "") -> List[CacheEntry]:
        """The folders and EXR files in folder ``dir`` under the server's root (``""``: the
        root), folders first, each file probed: its size, or why it is not a cache. Links that
        lead out of the root and hidden names are left out; the server lists at most 1000
        entries (a warning is logged when it cut the list). Raises RelitError ``PATH`` for a
        folder outside the root or one that does not exist."""
        reply = self.call("list_caches", pb.ListCaches(dir=os.fspath(dir)))
        if reply.truncated:
            log.warning("list_caches(%r): the server listed only the first %d entries", dir, len(reply.entries))
        return [CacheEntry(e.path, e.folder, e.width, e.height, e.fragments, e.error, e.bytes) for e in reply.entries]

    # -- render-farm jobs -------------------------------------------------------------------

    def submit_job(
        self,
        frames: str,
        cache: PathLike,
        rig: PathLike,
        output: PathLike,
        exposure: float = 0.0,
        no_shadows: bool = False,
        skip_existing: bool = False,
        name: str = "",
        mapping: str = "",
        overwrite: bool = False,
    ) -> Job:
        """Queues a render-farm job on the server and returns it (state ``"JOB_QUEUED"``).

        The server renders jobs in the background, one at a time in submission order, giving
        way to interactive sessions. ``frames`` is farm syntax (``"1-100x2"``, ``"1,5,10-20"``).
        ``cache``, ``rig`` and ``output`` are paths under the server's root, not files on this
        machine: ``cache`` and ``output`` may hold ``####`` / ``@@@@`` for the padded frame
        number (``output`` must, for more than one frame; ``.png`` or ``.exr``); ``rig`` is a
        rig file there, keyframes allowed (docs/rig.md "Animation"). ``exposure`` in stops;
        ``skip_existing`` keeps outputs that exist; ``name`` labels the job in lists and logs;
        ``mapping`` is a channel mapping for foreign caches; ``overwrite`` lets the job replace
        existing files that no relit job wrote. The job belongs to this connection's identity
        (``Job.owner``): only it, or an admin, may cancel it.

        Raises RelitError, naming the problem: ``BAD_INPUT`` (frames that do not parse, an
        output that is not .png / .exr or lacks padding, ...), ``PATH`` (a path outside the
        root or with ``..``, a missing cache or rig), ``BAD_RIG`` (the rig refused at a frame).
        """
        spec = JobSpec(
            frames=str(frames),
            cache=os.fspath(cache),
            rig=os.fspath(rig),
            output=os.fspath(output),
            exposure=float(exposure),
            no_shadows=bool(no_shadows),
            skip_existing=bool(skip_existing),
            name=name,
            mapping=mapping,
            overwrite=bool(overwrite),
        )
        return Job.from_pb(self.call("submit_job", pb.SubmitJob(spec=spec.to_pb())))

    def jobs(self) -> List[Job]:
        """Every job the server knows (including ones journaled before a restart), oldest first."""
        return [Job.from_pb(i) for i in self.call("list_jobs", pb.ListJobs()).jobs]

    def job(self, job: int) -> Job:
        """Job ``job``'s current state. Raises RelitError ``BAD_INPUT`` for an unknown job."""
        for j in self.jobs():
            if j.id == job:
                return j
        raise RelitError("BAD_INPUT", f"no job {job}")

    def cancel_job(self, job: int) -> None:
        """Cancels a job: a queued one never starts, a running one stops after the frame in
        hand; frames already done stay. Raises RelitError ``BAD_INPUT`` for an unknown job or
        one that has already ended, ``AUTH`` for another identity's job (only its owner or an
        admin may cancel it)."""
        self.call("cancel_job", pb.CancelJob(job=job))

    def watch_job(self, job: int, timeout: Timeout = None) -> JobWatch:
        """The job's updates as the server pushes them: an iterator of ``Job``, the first its
        current state, then one after every frame and state change; it stops after the update
        in which the job has ended (done, failed or cancelled).

        ``timeout`` (seconds from this call, None: no limit) bounds the whole watch: once it
        has passed, a step with no update in hand raises RelitError ``TIMEOUT`` (the watch
        stays open until closed). Also a context manager; closing it (or dropping it)
        before the job ends tells the server to stop pushing. Updates are kept while other
        calls run, up to ``JOB_UPDATE_BUFFER`` unread (the oldest dropped: each is the job's
        whole state). Raises RelitError ``BAD_INPUT`` for an unknown job.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        q: Deque[Job] = collections.deque(maxlen=JOB_UPDATE_BUFFER)
        # Listening before asking: the server pushes the current state straight after its Ack.
        with self._cond:
            self._job_watchers.setdefault(job, []).append(q)
        try:
            wait = self.timeout if deadline is None else _remaining(deadline, self.timeout)
            self._call("watch_job", pb.WatchJob(job=job, enabled=True), wait, send_lock=self._watch_lock)
        except BaseException:
            # Refused (unknown job) or no Ack: nothing to turn off; later pushes find no watcher.
            self._unwatch_job(job, q, turn_off=False)
            raise
        return JobWatch(self, job, q, deadline, timeout)

    def wait_job(self, job: int, timeout: Timeout = None) -> Job:
        """Waits for the job to end and returns its final state (``done``, or ``state``
        ``"JOB_FAILED"`` with ``error``, or ``"JOB_CANCELLED"``). Raises RelitError
        ``TIMEOUT`` if it has not ended within ``timeout`` seconds (None: waits for ever)."""
        with self.watch_job(job, timeout) as updates:
            last: Optional[Job] = None
            for last in updates:
                pass
        assert last is not None and last.ended, "a watch ends only after the update that ends the job"
        return last

    def _next_job_update(self, job: int, q: "Deque[Job]", deadline: Optional[float], timeout: Timeout) -> Job:
        """The oldest unread update in watcher ``q``; RelitError ``TIMEOUT`` past ``deadline``."""
        with self._cond:
            left = None if deadline is None else _remaining(deadline)
            self._cond.wait_for(lambda: bool(q) or self._closed is not None, left)
            if q:
                return q.popleft()
            if self._closed is not None:
                raise self._closed_error()
            raise RelitError(TIMEOUT, f"job {job} has not ended within {timeout} s")

    def _unwatch_job(self, job: int, q: "Deque[Job]", turn_off: bool, blocking: bool = True) -> None:
        """Removes watcher ``q``; the last watcher of a job still going turns its updates off.

        The WatchJob is sent without waiting for its Ack (the server answers with request id 0,
        and the reader drops that). ``blocking=False`` (from a finalizer, which may run on any
        thread, the reader's included) does not wait for another thread's WatchJob to go out:
        it leaves the updates on, and the reader drops them, finding no watcher, until the job
        ends."""
        with self._cond:
            watchers = self._job_watchers.get(job, [])
            watchers[:] = [w for w in watchers if w is not q]
            if watchers:
                return
            self._job_watchers.pop(job, None)
        if not turn_off or not self._watch_lock.acquire(blocking=blocking):
            return
        try:
            with self._cond:
                # A watcher that came meanwhile has asked for the updates (under the lock).
                if self._job_watchers.get(job) or self._closed is not None:
                    return
            try:
                self._send(self._envelope(0, "watch_job", pb.WatchJob(job=job, enabled=False)))
            except RelitError:
                pass  # the connection is gone, and its watches with it
        finally:
            self._watch_lock.release()

    # -- requests ---------------------------------------------------------------------------

    def call(self, body_name: str, message: Any, timeout: Any = _DEFAULT) -> Any:
        """Sends ``message`` as the Envelope's ``body_name`` field (e.g. ``"frame_request"``)
        and returns the reply's message (e.g. a ``relit_pb2.Frame``).

        The low-level door, for messages the typed methods do not send. Raises RelitError
        for an Error reply, for an earlier streamed request the server refused (see the module
        doc), for a closed connection (``CONNECTION``, or the server's reason such as
        ``BUSY``) and when no reply comes within ``timeout`` (``TIMEOUT``).
        """
        return self._call(body_name, message, self.timeout if timeout is _DEFAULT else timeout)

    def _call(self, body_name: str, message: Any, timeout: Timeout, send_lock: Optional[ContextManager[Any]] = None) -> Any:
        """``call``; ``send_lock`` is held while the request is sent (not while its reply is awaited)."""
        rid = next(self._ids)
        with self._cond:
            self._waiting[rid] = None
        try:
            with send_lock or contextlib.nullcontext():
                self._send(self._envelope(rid, body_name, message))
            env = self._wait_reply(rid, timeout)
        finally:
            with self._cond:
                self._waiting.pop(rid, None)
        # The server answers in order: an error for a streamed request sent before this one
        # has arrived by now, so it is reported here rather than lost.
        self._raise_stream_error()
        kind = env.WhichOneof("body")
        if kind == "error":
            raise from_error(env.error, rid)
        return getattr(env, kind)

    def send(self, body_name: str, message: Any, request_id: int = 0) -> None:
        """Sends one Envelope without waiting for a reply (request id 0: the server answers
        only if it refuses the request, and that error is raised by the next ``call``)."""
        self._raise_stream_error()
        self._send(self._envelope(request_id, body_name, message))

    def send_raw(self, data: bytes) -> None:
        """Writes ``data`` to the socket as it is (no framing): for tests of bad input."""
        self._send(bytes(data))

    @staticmethod
    def _envelope(rid: int, body_name: str, message: Any) -> "pb.Envelope":
        env = pb.Envelope(request_id=rid)
        try:
            getattr(env, body_name).CopyFrom(message)
        except AttributeError:
            raise ValueError(f"{body_name!r} is not a message of relit.v1.Envelope") from None
        return env

    def _send(self, data: Union[bytes, "pb.Envelope"]) -> None:
        buf = data if isinstance(data, bytes) else encode_frame(data)
        with self._cond:
            if self._closed is not None:
                raise self._closed_error()
        with self._send_lock:
            try:
                self._sock.sendall(buf)
            except OSError as e:
                with self._cond:
                    if self._closed is not None:
                        raise self._closed_error() from None
                raise RelitError(CONNECTION, f"sending to {self.address}: {e}") from None

    def _wait_reply(self, rid: int, timeout: Timeout) -> "pb.Envelope":
        with self._cond:
            done = self._cond.wait_for(lambda: self._waiting.get(rid) is not None or self._closed is not None, timeout)
            env = self._waiting.get(rid)
            if env is not None:
                return env
            if not done:
                raise RelitError(TIMEOUT, f"no reply to request {rid} within {timeout} s", rid)
            raise self._closed_error(rid)

    def _raise_stream_error(self) -> None:
        with self._cond:
            if not self._stream_errors:
                return
            first = self._stream_errors.popleft()
            more = len(self._stream_errors)
            self._stream_errors.clear()
        suffix = f" ({more} more refused as well)" if more else ""
        raise RelitError(first.code, f"a streamed request was refused: {first.message}{suffix}")

    def _closed_error(self, rid: int = 0) -> RelitError:
        assert self._closed is not None
        return RelitError(self._closed.code, self._closed.message, rid)

    # -- pushed frames ----------------------------------------------------------------------

    def _push_buffer(self, session: int, size: Optional[int]) -> None:
        with self._cond:
            old = self._pushed.get(session, ())
            self._pushed[session] = collections.deque(old, maxlen=size)

    def _next_pushed(self, session: int, timeout: Timeout, more: Callable[[], bool]) -> Optional[Frame]:
        """The oldest buffered pushed frame of ``session``; waits while ``more()`` says frames
        may still come. None on timeout or when ``more()`` turns false with nothing buffered."""
        with self._cond:
            ready = lambda: bool(self._pushed.get(session)) or self._closed is not None or not more()  # noqa: E731
            self._cond.wait_for(ready, timeout)
            q = self._pushed.get(session)
            if q:
                return q.popleft()
            if self._closed is not None:
                raise self._closed_error()
            return None

    def _pushed_dropped(self, session: int) -> int:
        with self._cond:
            return self._dropped.get(session, 0)

    def _notify(self) -> None:
        with self._cond:
            self._cond.notify_all()

    # -- the reader thread ------------------------------------------------------------------

    def _read_loop(self) -> None:
        why: RelitError
        try:
            while True:
                env = read_frame(self._sock, self.max_frame)
                if env is None:
                    why = RelitError(CONNECTION, f"the server at {self.address} closed the connection")
                    break
                self._route(env)
        except RelitError as e:
            why = e
        except Exception as e:  # a bug here must not leave callers waiting for ever
            log.exception("relit: the reader of %s failed", self.address)
            why = RelitError(CONNECTION, f"the client's reader failed: {e!r}")
        with self._cond:
            if self._closed is None:
                # An error just before the end of the stream is why the server closed it.
                closing = [e for e in self._stream_errors if e.code in _CLOSING_CODES]
                if closing:
                    self._stream_errors.remove(closing[-1])
                    c = closing[-1]
                    why = RelitError(c.code, f"{c.message} (the server closed the connection)")
                self._closed = why
            self._cond.notify_all()
        try:
            self._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def _route(self, env: "pb.Envelope") -> None:
        rid, kind = env.request_id, env.WhichOneof("body")
        with self._cond:
            if rid != 0:
                if rid in self._waiting:
                    self._waiting[rid] = env
                    self._cond.notify_all()
                else:
                    log.debug("relit: dropping a reply to request %d: nobody waits for it (timed out?)", rid)
            elif kind == "frame":
                q = self._pushed.get(env.frame.session)
                if q is None:
                    q = self._pushed[env.frame.session] = collections.deque(maxlen=DEFAULT_PUSH_BUFFER)
                if q.maxlen is not None and len(q) == q.maxlen:
                    self._dropped[env.frame.session] = self._dropped.get(env.frame.session, 0) + 1
                q.append(Frame(env.frame))
                self._cond.notify_all()
            elif kind == "job_info":
                watchers = self._job_watchers.get(env.job_info.job)
                if watchers:
                    update = Job.from_pb(env.job_info)
                    for q in watchers:
                        q.append(update)
                    self._cond.notify_all()
                else:
                    log.debug("relit: dropping an update of job %d: nobody watches it", env.job_info.job)
            elif kind == "error":
                e = from_error(env.error)
                log.debug("relit: %s refused a streamed request: %s", self.address, e)
                self._stream_errors.append(e)
                self._cond.notify_all()
            else:
                log.debug("relit: ignoring a %s with request id 0 from %s", kind, self.address)

