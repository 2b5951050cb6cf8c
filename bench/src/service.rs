//! Service benchmark (issue 5): edit-to-frame round trips over loopback TCP with a real
//! `relit_server::service` (in this process, port 0) at 720x301 with 100 lights and RGBA8
//! frames: p50 and p99; frames per second delivered while a client streams edits at 120 Hz
//! (asking for a frame per edit, and subscribed); and the round trip again while a render-farm
//! job runs on the same server (jobs yield to edits).
use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use relit_compute::Context;
use relit_proto::pb::{self, envelope::Body, Envelope};
use relit_proto::{read_frame, write_frame, DEFAULT_MAX_FRAME};
use relit_server::service::{run, Config, Limits, Listener, Tokens};
use tokio::net::TcpStream;

fn rig_json(n: usize) -> String {
    let lights: Vec<String> = (0..n)
        .map(|i| {
            let a = i as f32 * 0.37;
            format!(
                r#"{{"name": "l{i}", "type": "omni", "position": [{:.3}, {:.3}, {:.3}], "intensity": 0.3, "falloff": 2}}"#,
                3.0 * a.cos(),
                1.5 + (i % 5) as f32 * 0.3,
                1.0 + 2.0 * a.sin()
            )
        })
        .collect();
    format!(r#"{{"relit_rig": 1, "lights": [{}]}}"#, lights.join(",\n"))
}

async fn call(s: &mut TcpStream, rid: u64, body: Body) -> Body {
    write_frame(s, &Envelope { request_id: rid, body: Some(body) }).await.unwrap();
    read_frame(s, DEFAULT_MAX_FRAME).await.unwrap().unwrap().body.unwrap()
}

fn delta(session: u64, k: u64) -> Envelope {
    let mut fields = HashMap::new();
    let x = 2.0 + 0.5 * ((k as f64) * 0.1).sin();
    fields.insert("position".to_string(), pb::Value { kind: Some(pb::value::Kind::Vector(pb::Vector { v: vec![x, 2.0, 2.0] })) });
    Envelope { request_id: 0, body: Some(Body::LightDelta(pb::LightDelta { session, light: "l0".into(), fields, edit_id: k })) }
}

/// The round trip this bench printed before issue 10's rework (stop 8's note), and the
/// in-process edit of the same rig measured then (issue 3's bench): the machines' speed varies
/// several-fold, so only the ratio of the two carries over.
const PREVIOUS_ROUND_TRIP_P50: &str = "6.60-6.80 ms";
const PREVIOUS_IN_PROCESS: &str = "5.84 ms";

/// One light edit to RGBA8 pixels in host memory, in this process on the same cache and rig as
/// the service gets: the old code path without the network and the protocol. Median of 100.
fn in_process_edit_ms(ctx: &Context, cache: &relit_engine::Cache) -> f64 {
    let data = relit_server::cache_data(cache).unwrap();
    let rig =
        relit_compute::light::rig::parse_rig(&rig_json(100), "bench", &|p: &std::path::Path| Err(format!("{}: no images", p.display())))
            .unwrap();
    let mut s = relit_compute::scheduler::Scheduler::new(ctx, &data, &rig).unwrap();
    let mut times = Vec::new();
    for k in 0..110u64 {
        let mut l = rig.lights[0].clone();
        l.position[0] = 2.0 + 0.5 * ((k as f32) * 0.1).sin();
        let t = Instant::now();
        s.set_light(ctx, 0, l).unwrap();
        s.render_pixels(ctx, 0.0, relit_compute::frame::PixelFormat::SRGB8).unwrap();
        if k >= 10 {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    times[times.len() / 2]
}

pub fn run_bench(ctx: Arc<Context>, scene: &relit_engine::Scene) {
    let root = std::env::temp_dir().join(format!("relit-bench-serve-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let (cache, _) = scene.bake(&relit_engine::BakeOptions { width: 720, height: 301, ao_samples: 4, ..Default::default() }, None).unwrap();
    cache.write(&root.join("demo.exr")).unwrap();
    let baseline = in_process_edit_ms(&ctx, &cache);
    std::fs::write(root.join("job_rig.json"), animated_rig_json(50)).unwrap();
    std::fs::create_dir_all(root.join("job_out")).unwrap();
    let activity = Arc::new(relit_server::jobs::Activity::default());
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let jobs = relit_server::jobs::Jobs::start(ctx.clone(), root.canonicalize().unwrap(), &root.join(".jobs"), activity.clone(), None).unwrap();
        let limits = Limits { max_connections: 8, idle: Duration::from_secs(60), read_timeout: Duration::from_secs(10), grace: Duration::from_secs(5), ..Limits::default() };
        let config = Arc::new(Config::new(root.canonicalize().unwrap(), Tokens::none(), limits, ctx.clone(), Some(Arc::new(jobs)), activity));
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(run(vec![Listener::Tcp(listener)], config, async move {
            let _ = stop_rx.await;
        }));
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.set_nodelay(true).unwrap();
        call(&mut s, 1, Body::Hello(pb::Hello { protocol_version: 1, client: "bench".into(), token: String::new() })).await;
        let session = match call(&mut s, 2, Body::OpenSession(pb::OpenSession { cache: "demo.exr".into(), no_shadows: true, ..Default::default() })).await {
            Body::SessionOpened(o) => o.session,
            other => panic!("{other:?}"),
        };
        call(&mut s, 3, Body::SetRig(pb::SetRig { session, rig_json: rig_json(100) })).await;
        let frame_req = move || Body::FrameRequest(pb::FrameRequest { session, format: pb::PixelFormat::Rgba8 as i32, ..Default::default() });
        call(&mut s, 4, frame_req()).await;
        let mut lat = Vec::new();
        for k in 0..200u64 {
            let t = Instant::now();
            write_frame(&mut s, &delta(session, k + 1)).await.unwrap();
            match call(&mut s, 10 + k, frame_req()).await {
                Body::Frame(f) => assert_eq!(f.pixels.len(), 720 * 301 * 4),
                other => panic!("{other:?}"),
            }
            if k >= 10 {
                lat.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let p = |q: f64| lat[((lat.len() - 1) as f64 * q).round() as usize];
        println!(
            "\n== service (loopback TCP, 720x301, 100 lights, RGBA8 frames) ==\n\
             edit -> frame round trip: p50 {:.2} ms, p99 {:.2} ms (min {:.2}, max {:.2})",
            p(0.5),
            p(0.99),
            lat[0],
            lat[lat.len() - 1]
        );
        println!(
            "  baseline, this run: the same edit in-process (scheduler, no socket, no protocol): p50 {baseline:.2} ms; \
             the service adds {:.2} ms (round trip / in-process {:.2}x)",
            p(0.5) - baseline,
            p(0.5) / baseline
        );
        println!(
            "  previous figure (before the request/limits rework, same machine kind, lavapipe): round trip p50 {PREVIOUS_ROUND_TRIP_P50}, \
             in-process edit {PREVIOUS_IN_PROCESS}: compare the ratios, not the milliseconds"
        );
        // Edits at 120 Hz on a second connection-less writer: the same socket's write half.
        let (mut rd, mut wr) = s.into_split();
        let writer = tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_micros(8333));
            for k in 0..360u64 {
                tick.tick().await;
                if wr.write_all(&relit_proto::encode(&delta(session, 1000 + k))).await.is_err() {
                    break;
                }
                // One frame request per tick too: the server answers as fast as it renders.
                let env = Envelope { request_id: 5000 + k, body: Some(frame_req()) };
                if wr.write_all(&relit_proto::encode(&env)).await.is_err() {
                    break;
                }
            }
            wr
        });
        use tokio::io::AsyncWriteExt;
        let t = Instant::now();
        let mut frames = 0;
        let mut last_edit = 0;
        while frames < 360 {
            match read_frame(&mut rd, DEFAULT_MAX_FRAME).await.unwrap().unwrap().body.unwrap() {
                Body::Frame(f) => {
                    frames += 1;
                    last_edit = f.last_edit_id;
                }
                other => panic!("{other:?}"),
            }
        }
        let secs = t.elapsed().as_secs_f64();
        let writer_half = writer.await.unwrap();
        println!(
            "streaming edits at 120 Hz (3 s), one frame request per edit: {:.1} frames/s delivered, last frame includes edit {last_edit} of {}",
            frames as f64 / secs,
            1000 + 359
        );
        let (mut s, frames_sub) = subscribed(rd.reunite(writer_half).unwrap(), session).await;
        println!("streaming edits at 120 Hz (3 s), subscribed (max_fps 120): {frames_sub}");
        job_latency(&mut s, session, frame_req).await;
        let _ = stop_tx.send(());
        let _ = server.await;
    });
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("relit-bench-serve-{}", std::process::id())));
}

/// A rig of `n` omni lights whose intensities are keyed over frames 1..100 (every light
/// changes every frame: a job's heaviest case).
fn animated_rig_json(n: usize) -> String {
    let lights: Vec<String> = (0..n)
        .map(|i| {
            let a = i as f32 * 0.37;
            format!(
                r#"{{"name": "l{i}", "type": "omni", "position": [{:.3}, {:.3}, {:.3}], "intensity": {{"keys": [[1, 0.1], [100, 0.5]]}}, "falloff": 2}}"#,
                3.0 * a.cos(),
                1.5 + (i % 5) as f32 * 0.3,
                1.0 + 2.0 * a.sin()
            )
        })
        .collect();
    format!(r#"{{"relit_rig": 1, "lights": [{}]}}"#, lights.join(",\n"))
}

/// Streams edits at 120 Hz for 3 s while subscribed; returns the stream and a summary line.
async fn subscribed(mut s: TcpStream, session: u64) -> (TcpStream, String) {
    use tokio::io::AsyncWriteExt;
    let sub = pb::Subscribe {
        session,
        request: Some(pb::FrameRequest { session, format: pb::PixelFormat::Rgba8 as i32, ..Default::default() }),
        enabled: true,
        max_fps: 120,
    };
    write_frame(&mut s, &Envelope { request_id: 7000, body: Some(Body::Subscribe(sub)) }).await.unwrap();
    let (mut rd, mut wr) = s.into_split();
    let writer = tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_micros(8333));
        for k in 0..360u64 {
            tick.tick().await;
            if wr.write_all(&relit_proto::encode(&delta(session, 3000 + k))).await.is_err() {
                break;
            }
        }
        wr
    });
    let t = Instant::now();
    let (mut frames, mut last_edit, mut lag) = (0u32, 0u64, Vec::new());
    // Until the last edit is in a pushed frame (or 10 s).
    while last_edit < 3359 && t.elapsed() < Duration::from_secs(10) {
        let env = read_frame(&mut rd, DEFAULT_MAX_FRAME).await.unwrap().unwrap();
        if let Some(Body::Frame(f)) = env.body {
            frames += 1;
            last_edit = f.last_edit_id;
            if last_edit < 3000 {
                continue; // the frame pushed at once on subscribing: before this stream
            }
            // Edits sent by now minus edits in the frame: how far behind the pushed frame is.
            let sent = 3000 + (t.elapsed().as_secs_f64() * 120.0) as u64;
            lag.push(sent.min(3359).saturating_sub(last_edit));
        }
    }
    let secs = t.elapsed().as_secs_f64();
    let mut wr = writer.await.unwrap();
    let off = pb::Subscribe { session, request: None, enabled: false, max_fps: 0 };
    write_frame(&mut wr, &Envelope { request_id: 7001, body: Some(Body::Subscribe(off)) }).await.unwrap();
    let mut s = rd.reunite(wr).unwrap();
    // Drain to the unsubscribe's Ack (pushed frames may precede it).
    loop {
        let env = read_frame(&mut s, DEFAULT_MAX_FRAME).await.unwrap().unwrap();
        if env.request_id == 7001 {
            break;
        }
    }
    lag.sort_unstable();
    let line = format!(
        "{:.1} frames/s pushed, each at most {} edits behind (median {}), last frame includes edit {last_edit} of 3359",
        frames as f64 / secs,
        lag.last().copied().unwrap_or(0),
        lag.get(lag.len() / 2).copied().unwrap_or(0)
    );
    (s, line)
}

/// Edit -> frame round trips while a 100-frame job (50 animated lights, 720x301) runs.
async fn job_latency(s: &mut TcpStream, session: u64, frame_req: impl Fn() -> Body) {
    let spec = pb::JobSpec {
        frames: "1-100".into(),
        cache: "demo.exr".into(),
        rig: "job_rig.json".into(),
        output: "job_out/f.####.png".into(),
        no_shadows: true,
        name: "bench".into(),
        ..Default::default()
    };
    let job = match call(s, 8000, Body::SubmitJob(pb::SubmitJob { spec: Some(spec) })).await {
        Body::JobInfo(i) => i.job,
        other => panic!("{other:?}"),
    };
    let done = |b: Body| match b {
        Body::JobList(l) => l.jobs.iter().find(|j| j.job == job).map_or(0, |j| j.frames_done),
        other => panic!("{other:?}"),
    };
    // Let the job get going, then edit while it runs.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let before = done(call(s, 8001, Body::ListJobs(pb::ListJobs {})).await);
    let mut lat = Vec::new();
    let t0 = Instant::now();
    for k in 0..100u64 {
        let t = Instant::now();
        write_frame(s, &delta(session, 9000 + k)).await.unwrap();
        match call(s, 9000 + k, frame_req()).await {
            Body::Frame(_) => {}
            other => panic!("{other:?}"),
        }
        lat.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let secs = t0.elapsed().as_secs_f64();
    let during = done(call(s, 8002, Body::ListJobs(pb::ListJobs {})).await) - before;
    lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let p = |q: f64| lat[((lat.len() - 1) as f64 * q).round() as usize];
    println!(
        "with a 100-frame job running (50 animated lights): edit -> frame p50 {:.2} ms, p99 {:.2} ms; the job did {during} frames in those {secs:.1} s (it yields to edits), {before} before",
        p(0.5),
        p(0.99)
    );
    // The first edit after a quiet spell lands while a job frame renders: it waits for the
    // slice of that frame on the device, not for the whole frame.
    let mut first = Vec::new();
    for k in 0..8u64 {
        tokio::time::sleep(Duration::from_millis(700)).await;
        let t = Instant::now();
        write_frame(s, &delta(session, 9500 + k)).await.unwrap();
        match call(s, 9500 + k, frame_req()).await {
            Body::Frame(_) => {}
            other => panic!("{other:?}"),
        }
        first.push(t.elapsed().as_secs_f64() * 1e3);
    }
    first.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "first edit after 0.7 s of quiet, the job rendering: median {:.2} ms, max {:.2} ms (the job's frames are submitted a few dispatches at a time)",
        first[first.len() / 2],
        first[first.len() - 1]
    );
    let _ = call(s, 8003, Body::CancelJob(pb::CancelJob { job })).await;
}
