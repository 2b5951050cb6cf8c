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
