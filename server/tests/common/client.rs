//! A small protocol client over a real socket, for tests that speak to `relit serve` frame by
//! frame (the Python client is tested on its own, clients/python/tests).
use std::time::{Duration, Instant};

use relit_proto::pb::{self, envelope::Body, Envelope};
use relit_proto::{read_frame, write_frame, DEFAULT_MAX_FRAME};
use tokio::net::TcpStream;

pub struct Client {
    pub stream: TcpStream,
    next: u64,
}

impl Client {
    pub async fn connect(addr: &str) -> Client {
        let stream = TcpStream::connect(addr).await.unwrap();
        stream.set_nodelay(true).unwrap();
        Client { stream, next: 1 }
    }

    pub async fn send(&mut self, body: Body) -> u64 {
        let rid = self.next;
        self.next += 1;
        write_frame(&mut self.stream, &Envelope { request_id: rid, body: Some(body) }).await.unwrap();
        rid
    }

    /// Sends with request id 0: a streamed delta, which the server does not answer.
    pub async fn stream(&mut self, body: Body) {
        write_frame(&mut self.stream, &Envelope { request_id: 0, body: Some(body) }).await.unwrap();
    }

    /// The next frame from the server (None: it closed the connection).
    pub async fn read(&mut self) -> Option<Envelope> {
        read_frame(&mut self.stream, DEFAULT_MAX_FRAME).await.ok().flatten()
    }

    pub async fn call(&mut self, body: Body) -> Body {
        let rid = self.send(body).await;
        let env = self.read().await.expect("a reply");
        assert_eq!(env.request_id, rid);
        env.body.unwrap()
    }

    /// [`Client::call`] on a connection that may also get pushed frames (request id 0):
    /// they are skipped; returns the reply and how many were skipped.
    pub async fn call_among_pushed(&mut self, body: Body) -> (Body, usize) {
        let rid = self.send(body).await;
        let mut pushed = 0;
        loop {
            let env = self.read().await.expect("a reply");
            if env.request_id == rid {
                return (env.body.unwrap(), pushed);
            }
            assert_eq!(env.request_id, 0, "a reply to another request");
            pushed += 1;
        }
    }

    pub async fn try_hello(addr: &str, token: &str) -> (Client, Body) {
        let mut c = Client::connect(addr).await;
        let reply = c.call(Body::Hello(pb::Hello { protocol_version: 1, client: "test".into(), token: token.into() })).await;
        (c, reply)
    }

    pub async fn hello_with(addr: &str, token: &str) -> Client {
        let (c, reply) = Client::try_hello(addr, token).await;
        assert!(matches!(reply, Body::HelloReply(_)), "{reply:?}");
        c
    }

    pub async fn hello(addr: &str) -> Client {
        Client::hello_with(addr, "").await
    }

    pub async fn open_session(&mut self, o: pb::OpenSession) -> Body {
        self.call(Body::OpenSession(o)).await
    }

    /// A session on `cache` without shadows.
    pub async fn open(&mut self, cache: &str) -> u64 {
        match self.open_session(pb::OpenSession { cache: cache.into(), no_shadows: true, ..Default::default() }).await {
            Body::SessionOpened(s) => s.session,
            other => panic!("{other:?}"),
        }
    }

    pub async fn set_rig(&mut self, session: u64, json: &str) -> Body {
        self.call(Body::SetRig(pb::SetRig { session, rig_json: json.into() })).await
    }

    pub async fn rig(&mut self, session: u64, json: &str) {
        match self.set_rig(session, json).await {
            Body::Ack(_) => {}
            other => panic!("{other:?}"),
        }
    }

    pub async fn frame(&mut self, session: u64) -> pb::Frame {
        match self.call(Body::FrameRequest(pb::FrameRequest { session, ..Default::default() })).await {
            Body::Frame(f) => f,
            other => panic!("{other:?}"),
        }
    }

    /// A frame and how long it took.
    pub async fn timed_frame(&mut self, session: u64) -> Duration {
        let t = Instant::now();
        self.frame(session).await;
        t.elapsed()
    }

    // ---- render-farm jobs (server/tests/jobs.rs, serve_farm.rs): a watched job's updates are
    // pushed (request id 0) among the replies, so these calls skip them ----

    /// The reply to `body`, pushed frames before it skipped.
    pub async fn reply(&mut self, body: Body) -> Body {
        self.call_among_pushed(body).await.0
    }

    pub async fn submit_job(&mut self, spec: pb::JobSpec) -> Body {
        self.reply(Body::SubmitJob(pb::SubmitJob { spec: Some(spec) })).await
    }

    /// Submits a job that must be accepted.
    pub async fn accepted_job(&mut self, spec: pb::JobSpec) -> pb::JobInfo {
        match self.submit_job(spec.clone()).await {
            Body::JobInfo(i) => i,
            other => panic!("{spec:?} refused: {other:?}"),
        }
    }

    pub async fn list_jobs(&mut self) -> Vec<pb::JobInfo> {
        match self.reply(Body::ListJobs(pb::ListJobs {})).await {
            Body::JobList(l) => l.jobs,
            other => panic!("{other:?}"),
        }
    }

    /// The next pushed JobInfo, which must come `within` (a job stuck longer fails the test).
    pub async fn pushed_job(&mut self, within: Duration) -> pb::JobInfo {
        let env = tokio::time::timeout(within, self.read())
            .await
            .unwrap_or_else(|_| panic!("no job update within {within:?}"))
            .expect("an update, not a close");
        assert_eq!(env.request_id, 0, "a reply where a pushed update was expected");
        match env.body.unwrap() {
            Body::JobInfo(i) => i,
            other => panic!("{other:?}"),
        }
    }

    /// Watches `job` until a pushed state of it satisfies `want` or it has ended, each update
    /// coming `within`: every state pushed on the way, the last one last.
    pub async fn watch_job_until(&mut self, job: u64, within: Duration, want: impl Fn(&pb::JobInfo) -> bool) -> Vec<pb::JobInfo> {
        assert!(matches!(self.reply(Body::WatchJob(pb::WatchJob { job, enabled: true })).await, Body::Ack(_)));
        let mut seen = Vec::new();
        loop {
            let i = self.pushed_job(within).await;
            let end = i.job == job && (want(&i) || job_ended(&i));
            seen.push(i);
            if end {
                return seen;
            }
        }
    }

    /// Watches `job` until it has ended; its last state.
    pub async fn ended_job(&mut self, job: u64, within: Duration) -> pb::JobInfo {
        self.watch_job_until(job, within, |_| false).await.pop().unwrap()
    }
}

/// Whether a job is DONE, FAILED or CANCELLED.
pub fn job_ended(i: &pb::JobInfo) -> bool {
    matches!(pb::JobState::try_from(i.state), Ok(pb::JobState::JobDone | pb::JobState::JobFailed | pb::JobState::JobCancelled))
}

/// The code and message of an error reply.
pub fn error_of(b: Body) -> (pb::ErrorCode, String) {
    match b {
        Body::Error(e) => (pb::ErrorCode::try_from(e.code).unwrap(), e.message),
        other => panic!("expected an error, got {other:?}"),
    }
}

/// A rig of `n` spot lights (distinct names and positions), as rig JSON.
pub fn spots(n: usize) -> String {
    let lights: Vec<String> = (0..n)
        .map(|i| {
            let x = (i % 17) as f64 * 0.3 - 2.4;
            format!(r#"{{"name": "l{i}", "type": "spot", "position": [{x}, 3, 3], "aim": [0, 0.5, 0], "intensity": 2, "width": 0.6, "height": 0.6}}"#)
        })
        .collect();
    format!(r#"{{"relit_rig": 1, "lights": [{}]}}"#, lights.join(",\n"))
}
