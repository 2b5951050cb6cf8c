"""End to end: the client against a real ``relit serve`` (conftest.py starts it on port 0)."""
import copy
import json
import math
import socket
import struct
import threading

import numpy as np
import pytest

import relit
from relit import relit_pb2 as pb
from relit.framing import encode_frame, read_frame

from conftest import HEIGHT, RIG, WIDTH, serves_a_client, start_server


def fresh_frame(server, rig, **frame_args) -> relit.Frame:
    """The first frame of a new session (new connection) with ``rig``: the batch reference."""
    with relit.connect(server.address, client="pytest-ref") as c, c.open("demo.exr", no_shadows=True) as s:
        s.set_rig(rig)
        return s.frame(**frame_args)


def with_light(rig, name, **fields):
    r = copy.deepcopy(rig)
    for light in r["lights"]:
        if light["name"] == name:
            light.update(fields)
    return r


# -- the session ------------------------------------------------------------------------------


def test_hello_and_the_session_header(client, session):
    info = client.server_info
    assert info.protocol_version == 1 and info.server.startswith("relit") and info.device
    assert (session.width, session.height) == (WIDTH, HEIGHT)
    assert session.id > 0 and session.scene_hash


def test_rgba8_and_png_frames_hold_the_same_pixels(session, tmp_path):
    raw = session.frame()
    png = session.frame("png")
    assert raw.array.shape == (HEIGHT, WIDTH, 4) and raw.array.dtype == np.uint8
    assert np.array_equal(png.array, raw.array)
    png.save(tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes() == png.data
    assert set(raw.timings) == {"lights_ms", "reduce_ms", "encode_ms", "total_ms"}
    assert [s.light for s in raw.shadows] == ["key", "fill"]
    assert all(s.state == "SHADOW_OFF" for s in raw.shadows)  # opened with no_shadows


def test_a_delta_changes_only_that_light(server, session):
    before = session.frame()
    eid = session.edit("key", color=[1.0, 0.4, 0.2], ack=True)
    after = session.frame()
    assert after.last_edit_id == eid
    # One light changed: one light kernel ran; the others' contributions were reused.
    assert after.lights_dispatched == 1
    assert after.data != before.data
    # Exactly the frame a fresh session renders for the edited rig.
    assert after.data == fresh_frame(server, with_light(RIG, "key", color=[1.0, 0.4, 0.2])).data


def test_a_burst_of_1000_deltas_coalesces_into_one_render(server, session):
    session.frame()
    last = 0
    for k in range(1000):
        last = session.edit("key", intensity=20 + k * 0.01)  # streamed: request id 0, no Ack
    f = session.frame()
    assert f.last_edit_id == last == session.last_edit_id
    assert f.lights_dispatched == 1, "1000 deltas to one light: one light kernel, not 1000 renders"
    assert f.data == fresh_frame(server, with_light(RIG, "key", intensity=20 + 999 * 0.01)).data


def test_mute_and_solo_are_deltas(server, session):
    only_key = {"relit_rig": 1, "lights": [RIG["lights"][0]]}
    session.mute("fill")
    assert session.frame().data == fresh_frame(server, only_key).data
    session.mute("fill", on=False)
    assert session.frame().data == fresh_frame(server, RIG).data
    session.solo("key")
    assert session.frame().data == fresh_frame(server, only_key).data


def test_a_placed_highlight_lands_within_two_pixels_of_the_target(client):
    # A specular-only light (diffuse 0): the frame is its highlight (server/tests/manipulate.rs).
    rig = {"relit_rig": 1, "lights": [{"name": "spec", "type": "omni", "position": [1, 3, 3], "intensity": 10, "diffuse": 0}]}
    with client.open("demo.exr", no_shadows=True) as s:
        s.set_rig(rig)
        # Targets on the painted sphere away from its rim (manipulate.rs's, scaled to 96 x 40).
        for tx, ty in [(20, 18), (25, 16), (16, 22)]:
            eid = s.place_highlight("spec", tx, ty)
            # -10 stops keep the peak below 255, so the brightest pixel is one pixel.
            f = s.frame(exposure=-10.0)
            assert f.last_edit_id == eid and f.lights_dispatched == 1
            lum = f.array[..., :3].astype(int).sum(axis=2)
            assert lum.max() < 3 * 255, "the highlight clips: lower the exposure"
            by, bx = np.unravel_index(np.argmax(lum), lum.shape)
            d = math.hypot(bx - tx, by - ty)
            assert d <= 2.0, f"highlight at ({bx}, {by}), target ({tx}, {ty}): {d:.2f} px"
            # The reply says where the light went, and the session's rig (GetRig) agrees.
            placed = s.placement
            assert placed.light == "spec" and len(placed.position) == 3
            saved = s.get_rig()["lights"][0]["position"]
            assert [np.float32(v) for v in saved] == [np.float32(v) for v in placed.position]


def test_get_rig_has_every_edit_and_save_rig_writes_it(session, tmp_path):
    session.edit("key", intensity=7.5)
    session.mute("fill")
    rig = session.get_rig()
    key = next(l for l in rig["lights"] if l["name"] == "key")
    fill = next(l for l in rig["lights"] if l["name"] == "fill")
    assert key["intensity"] == 7.5 and fill["mute"] is True
    session.save_rig(tmp_path / "saved.json")
    assert json.loads((tmp_path / "saved.json").read_text()) == rig


def settled_frame(session) -> relit.Frame:
    """The session's settled frame (a frame after a frame with no edit between settles, once
    shadows are exact): bit-identical whatever edits led there."""
    for _ in range(200):
        f = session.frame()
        if f.settled:
            return f
    raise AssertionError("no settled frame after 200 frames")


def test_blockers_are_edited_as_dicts_and_read_back(session):
    before = settled_frame(session)
    session.edit("key", blockers=[{"name": "flag", "center": [1, 2, 1], "yaxis": [0, 0, 1], "width": 0.6, "height": 0.6}])
    blocked = session.frame()
    assert blocked.data != before.data, "a blocker in the key's beam changes the frame"
    key = next(l for l in session.get_rig()["lights"] if l["name"] == "key")
    assert key["blockers"][0]["name"] == "flag" and key["blockers"][0]["width"] == 0.6
    with pytest.raises(relit.RelitError) as e:
        session.edit("key", blockers=[{"center": [1, 2, 1], "width": -1}], ack=True)
    assert e.value.code == "BAD_RIG" and "blockers[0].width" in str(e.value)
    session.edit("key", blockers=[])
    assert settled_frame(session).data == before.data


def test_list_caches_lists_what_open_takes(client, server):
    sub = server.root / "browse" / "sq010"
    sub.mkdir(parents=True, exist_ok=True)
    (server.root / "browse" / "broken.exr").write_bytes(b"not an EXR")
    import shutil

    shutil.copy(server.root / "demo.exr", sub / "copy.exr")
    top = {e.path: e for e in client.list_caches()}
    assert top["demo.exr"].is_cache and (top["demo.exr"].width, top["demo.exr"].height) == (WIDTH, HEIGHT)
    assert top["browse"].folder
    inside = client.list_caches("browse")
    assert [e.path for e in inside] == ["browse/sq010", "browse/broken.exr"]
    assert not inside[1].is_cache and "broken.exr" in inside[1].error
    (copy,) = client.list_caches("browse/sq010")
    with client.open(copy.path, no_shadows=True) as s:
        assert (s.width, s.height) == (copy.width, copy.height)
    with pytest.raises(relit.RelitError) as e:
        client.list_caches("../..")
    assert e.value.code == "PATH"


def test_a_placed_shadow_is_an_edit(session):
    # The sphere's centre pixel onto the floor below-right (manipulate.rs's, scaled).
    eid = session.place_shadow("key", (20, 18), (30, 36))
    f = session.frame()
    assert f.last_edit_id == eid and f.lights_dispatched == 1


def test_two_sessions_on_two_connections_do_not_disturb_each_other(server):
    with relit.connect(server.address) as ca, relit.connect(server.address) as cb:
        a, b = ca.open("demo.exr", no_shadows=True), cb.open("demo.exr", no_shadows=True)
        a.set_rig(RIG)
        b.set_rig(RIG)
        fb = b.frame()
        failures = []

        def edit_a():
            try:
                for k in range(50):
                    a.edit("key", intensity=5 + k, color=[1, 0.5, 0.5])
                    if k % 10 == 0:
                        a.frame()
                a.edit("fill", mute=True, ack=True)
                a.frame()
            except Exception as e:  # reported below, on the test's thread
                failures.append(e)

        t = threading.Thread(target=edit_a)
        t.start()
        frames_b = []
        while t.is_alive() or not frames_b:
            frames_b.append(b.frame())
        t.join()
        assert not failures, failures
        assert all(f.data == fb.data for f in frames_b), "session B changed while A was edited"
        assert all(f.last_edit_id == 0 for f in frames_b)
        assert a.frame().data != fb.data


def test_a_streamed_refusal_comes_back_on_the_next_call(session):
    session.edit("key", intensity=float("nan"))
    with pytest.raises(relit.RelitError) as e:
        session.frame()
    assert e.value.code == "BAD_RIG" and "intensity" in e.value.message
    session.frame()  # reported once; the session goes on


def test_a_frame_over_the_clients_maximum_closes_the_connection(server):
    with relit.connect(server.address, max_frame=1000) as c, c.open("demo.exr", no_shadows=True) as s:
        s.set_rig(RIG)
        with pytest.raises(relit.RelitError) as e:
            s.frame()  # 96 * 40 * 4 bytes
        assert e.value.code == "CONNECTION" and "maximum" in e.value.message
    serves_a_client(server)


# -- bad input: a typed error (or a closed connection), and the server serves the next client --


def raw(server) -> socket.socket:
    host, port = server.address.rsplit(":", 1)
    s = socket.create_connection((host, int(port)))
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    s.settimeout(30)
    return s


def error_then_closed(s: socket.socket) -> str:
    env = read_frame(s)
    assert env is not None and env.WhichOneof("body") == "error", env
    assert read_frame(s) is None, "the server closes the connection after this error"
    return pb.ErrorCode.Name(env.error.code)


def test_truncated_frame(server):
    with raw(server) as s:
        s.sendall(struct.pack(">I", 100) + b"x" * 10)
    serves_a_client(server)


def test_oversize_frame(server):
    with raw(server) as s:
        s.sendall(struct.pack(">I", (64 << 20) + 1))  # just over the server's 64 MiB
        assert error_then_closed(s) == "TOO_LARGE"
    serves_a_client(server)


def test_garbage_bytes(server):
    with raw(server) as s:
        s.sendall(b"\x00\x00\x00\x05\xff\xff\xff\xff\xff")
        assert error_then_closed(s) == "BAD_FRAME"
    serves_a_client(server)


def test_an_unknown_message_type(server):
    # An Envelope holding only field 100 (varint 1): a message type this server does not know.
    unknown = b"\xa0\x06\x01"
    with raw(server) as s:  # before Hello: refused and closed
        s.sendall(struct.pack(">I", len(unknown)) + unknown)
        assert error_then_closed(s) == "UNEXPECTED"
    # After Hello the framing is intact: answered (with its own request id, 77, which no call
    # waits for) and the connection goes on.
    with relit.connect(server.address) as c:
        c.send_raw(struct.pack(">I", len(unknown) + 2) + b"\x08\x4d" + unknown)  # request id 77
        with pytest.raises(relit.RelitError) as e:
            c.call("close_session", pb.CloseSession(session=0))
        assert e.value.code == "NO_SESSION", e.value
        assert not c.closed and c.wait_closed(0.5) is None
    serves_a_client(server)


def test_an_unknown_message_type_after_hello_is_answered_in_place(server):
    """UNEXPECTED echoing the request id; the connection is kept."""
    with raw(server) as s:
        s.sendall(encode_frame(pb.Envelope(request_id=1, hello=pb.Hello(protocol_version=1, client="pytest"))))
        assert read_frame(s).WhichOneof("body") == "hello_reply"
        unknown = b"\x08\x4d\xa0\x06\x01"  # request id 77, then field 100
        s.sendall(struct.pack(">I", len(unknown)) + unknown)
        env = read_frame(s)
        assert env is not None and env.request_id == 77 and pb.ErrorCode.Name(env.error.code) == "UNEXPECTED", env
        s.sendall(encode_frame(pb.Envelope(request_id=2, close_session=pb.CloseSession(session=0))))
        env = read_frame(s)
        assert env.request_id == 2 and pb.ErrorCode.Name(env.error.code) == "NO_SESSION"


def test_a_message_before_hello(server):
    with raw(server) as s:
        s.sendall(encode_frame(pb.Envelope(request_id=1, frame_request=pb.FrameRequest(session=1))))
        assert error_then_closed(s) == "UNEXPECTED"
    serves_a_client(server)


def test_wrong_protocol_version(server):
    with raw(server) as s:
        s.sendall(encode_frame(pb.Envelope(request_id=1, hello=pb.Hello(protocol_version=99, client="pytest"))))
        assert error_then_closed(s) == "VERSION"
    serves_a_client(server)


def test_bad_token(relit_bin, server_root, server, monkeypatch):
    guarded = start_server(relit_bin, server_root, ["--token", "secret"], "token")
    try:
        monkeypatch.delenv("RELIT_TOKEN", raising=False)
        for token in ("wrong", None):
            with pytest.raises(relit.RelitError) as e:
                relit.connect(guarded.address, token=token)
            assert e.value.code == "AUTH"
        with relit.connect(guarded.address, token="secret") as c, c.open("demo.exr", no_shadows=True) as s:
            s.set_rig(RIG)
            assert s.frame().width == WIDTH
        # Left out, the token comes from RELIT_TOKEN (not from a script or a command line).
        monkeypatch.setenv("RELIT_TOKEN", "secret")
        with relit.connect(guarded.address) as c:
            assert c.server_info.protocol_version == 1
        monkeypatch.setenv("RELIT_TOKEN", "wrong")
        with pytest.raises(relit.RelitError) as e:
            relit.connect(guarded.address)
        assert e.value.code == "AUTH"
    finally:
        guarded.stop()
    serves_a_client(server)


def test_paths_escaping_the_root(client, server):
    for path in ("../x.exr", "../../etc/passwd", "/etc/passwd", "missing.exr"):
        with pytest.raises(relit.RelitError) as e:
            client.open(path)
        assert e.value.code == "PATH", (path, e.value)
    serves_a_client(server)


def test_nan_in_a_delta(session, server):
    with pytest.raises(relit.RelitError) as e:
        session.edit("key", intensity=float("nan"), ack=True)
    assert e.value.code == "BAD_RIG"
    assert '"key"' in e.value.message and "intensity" in e.value.message and "not a finite" in e.value.message
    with pytest.raises(relit.RelitError) as e:
        session.edit("key", position=[0, float("nan"), 1], ack=True)
    assert e.value.code == "BAD_RIG" and "position" in e.value.message
    assert session.frame().width == WIDTH  # the same connection goes on
    serves_a_client(server)


def test_other_refusals_are_typed(session):
    cases = [
        (lambda: session.edit("nope", intensity=1, ack=True), "BAD_RIG"),
        (lambda: session.edit("key", roundness=-1, ack=True), "BAD_RIG"),
        (lambda: session.set_rig({"relit_rig": 1, "lights": [{"name": "x"}]}), "BAD_RIG"),
        (lambda: session.place_highlight("key", 999, 0), "BAD_INPUT"),
        (lambda: session.client.call("frame_request", pb.FrameRequest(session=session.id + 1000)), "NO_SESSION"),
    ]
    for run, code in cases:
        with pytest.raises(relit.RelitError) as e:
            run()
        assert e.value.code == code, e.value


# -- features the server is gaining -------------------------------------------------------------


def pushed_with(session, eid, timeout=30.0) -> relit.Frame:
    """The first pushed frame that includes edit ``eid`` (earlier pushed frames are passed over)."""
    for f in session.frames(timeout=timeout):
        if f.last_edit_id >= eid:
            return f
    pytest.fail(f"no pushed frame including edit {eid} within {timeout} s")


def test_subscribed_frames_are_pushed_and_kept_apart_from_replies(server, session):
    session.subscribe()
    eid = session.edit("key", intensity=25, ack=True)
    f = pushed_with(session, eid)
    assert f.last_edit_id == eid and f.width == WIDTH
    assert f.data == fresh_frame(server, with_light(RIG, "key", intensity=25)).data
    # A reply while subscribed is the reply (matched by request id), never a pushed frame.
    eid2 = session.edit("key", intensity=30, ack=True)
    reply = session.frame()
    assert reply.last_edit_id == eid2
    session.unsubscribe()
    assert not session.subscribed
    # Unsubscribed: frames() drains what is buffered, then ends instead of waiting.
    drained = []
    t = threading.Thread(target=lambda: drained.extend(session.frames()), daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive(), "frames() kept waiting after unsubscribe"
    assert all(f.last_edit_id <= eid2 for f in drained)


def test_a_pushed_frame_follows_each_change(session):
    session.subscribe(format="png")
    for k in range(3):
        eid = session.edit("fill", intensity=2 + k, ack=True)
        f = pushed_with(session, eid)
        assert f.last_edit_id == eid and f.format == "png" and f.array.shape == (HEIGHT, WIDTH, 4)
    session.unsubscribe()


def test_a_streamed_burst_is_pushed_as_its_latest_state(server, session):
    session.subscribe()
    last = 0
    for k in range(200):
        last = session.edit("key", intensity=10 + k * 0.05)
    f = pushed_with(session, last)
    assert f.last_edit_id == last
    assert f.data == fresh_frame(server, with_light(RIG, "key", intensity=10 + 199 * 0.05)).data
    session.unsubscribe()


def test_adding_and_removing_a_light(server, session):
    rim = {"name": "rim", "type": "omni", "position": [1, 2, -2], "intensity": 3, "falloff": 2}
    eid = session.add_light(rim)
    f = session.frame()
    assert f.last_edit_id == eid and [s.light for s in f.shadows] == ["key", "fill", "rim"]
    assert f.data == fresh_frame(server, {"relit_rig": 1, "lights": RIG["lights"] + [rim]}).data
    eid = session.remove_light("rim")
    f = session.frame()
    assert f.last_edit_id == eid and f.data == fresh_frame(server, RIG).data
    with pytest.raises(relit.RelitError) as e:
        session.add_light({"name": "key", "type": "omni", "position": [0, 2, 0]})
    assert e.value.code == "BAD_RIG"  # a duplicate name
    with pytest.raises(relit.RelitError) as e:
        session.remove_light("rim")
    assert e.value.code == "BAD_RIG"


def test_pick_names_the_object_and_the_lights(session):
    r = session.pick(20, 18)  # on the painted sphere
    assert r.object_id == 4
    assert r.object_name == "painted_sphere"  # the cache's relit.objects, from the demo's meshes
    assert r.brightest_light in ("key", "fill") and r.lights[0] == r.brightest_light
    assert set(r.lights) <= {"key", "fill"}
    session.mute("key")
    assert session.pick(20, 18).brightest_light == "fill"


def test_a_region_is_the_crop_of_the_full_frame(session):
    full = session.frame().array
    f = session.frame(region=(10, 5, 30, 20))
    assert (f.width, f.height) == (30, 20)
    assert np.array_equal(f.array, full[5:25, 10:40])


def test_a_half_size_frame_is_box_filtered(session):
    full = session.frame().array.astype(float)
    f = session.frame(scale=2)
    assert (f.width, f.height) == (WIDTH // 2, HEIGHT // 2)
    box = full.reshape(HEIGHT // 2, 2, WIDTH // 2, 2, 4).mean(axis=(1, 3))
    # Averaging sRGB bytes here and linear values on the server differ at edges, by a few levels.
    assert np.abs(f.array.astype(float) - box).mean() < 4.0


def test_rgba16f_frames_are_linear_halves(session):
    ref = session.frame().array
    f = session.frame("rgba16f")
    a = f.array
    assert a.dtype == np.float16 and a.shape == (HEIGHT, WIDTH, 4)
    assert len(f.data) == WIDTH * HEIGHT * 4 * 2
    lin = np.clip(a[..., :3].astype(np.float64), 0, 1)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    # Half floats carry ~11 bits: after sRGB encoding and rounding, within 2 levels of RGBA8.
    assert np.abs(np.round(srgb * 255) - ref[..., :3]).max() <= 2


def test_exr_frames_are_openexr_files(session, tmp_path):
    f = session.frame("exr")
    assert f.format == "exr" and f.data[:4] == b"\x76\x2f\x31\x01"  # the OpenEXR magic number
    with pytest.raises(ValueError):
        f.array
    f.save(tmp_path / "f.exr")
    assert (tmp_path / "f.exr").read_bytes() == f.data


def test_exr_frames_with_light_aovs_hold_each_lights_layer(session):
    f = session.frame("exr", light_aovs=True)
    header = f.data[:4096]  # channel names are plain text in an OpenEXR header
    for light in RIG["lights"]:
        assert f"{light['name']}.R".encode() in header, light["name"]
    assert b"emission.R" in header
    with pytest.raises(ValueError, match="light_aovs"):
        session.frame("png", light_aovs=True)


def test_a_unix_socket_listener(relit_bin, server_root, tmp_path):
    path = tmp_path / "relit.sock"
    srv = start_server(relit_bin, server_root, [], "unix", unix=path)
    try:
        with relit.connect(srv.address) as c, c.open("demo.exr", no_shadows=True) as s:
            s.set_rig(RIG)
            assert s.frame().width == WIDTH
    finally:
        srv.stop()


def test_the_server_is_still_serving_at_the_end(server):
    serves_a_client(server)


def test_a_subscription_at_10_fps_pushes_at_most_10_frames_a_second(session):
    # 1 s of streamed edits at about 200 Hz: the server pushes at most max_fps frames a second
    # (plus the one pushed at once on subscribing, and the final settled one).
    import time

    session.subscribe(max_fps=10, buffer=None)
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() - t0 < 1.0:
        session.edit("key", intensity=10 + k * 0.01)
        k += 1
        time.sleep(0.005)
    last = session.last_edit_id
    frames = list(session.frames(timeout=1.5))
    elapsed = time.perf_counter() - t0
    session.unsubscribe()
    assert frames and frames[-1].last_edit_id == last, "the newest edit reaches a pushed frame"
    assert len(frames) <= 10 * elapsed + 2, f"{len(frames)} frames in {elapsed:.2f} s at max_fps 10"
    with pytest.raises(ValueError, match="max_fps"):
        session.subscribe(max_fps=-1)


def test_a_frame_budget_previews_a_moving_light_and_the_settle_is_full_quality(relit_bin, server_root, server, monkeypatch):
    # 0.001 ms: no frame fits. Which factor is fastest depends on this machine's timings, so the
    # server is told to preview at 1/8 (RELIT_PREVIEW_FACTOR, for tests): every frame of a drag
    # renders the moving light reduced and says so.
    monkeypatch.setenv("RELIT_PREVIEW_FACTOR", "8")
    budgeted = start_server(relit_bin, server_root, [], "budget")
    try:
        with relit.connect(budgeted.address, client="pytest-budget") as c:
            frame_budget_session(server, c)
    finally:
        budgeted.stop()


def frame_budget_session(server, client):
    with client.open("demo.exr", no_shadows=True, frame_budget_ms=0.001) as s:
        s.set_rig(RIG)
        s.frame()
        for k in range(3):
            s.edit("key", position=[2 + 0.1 * k, 3, 3])
            f = s.frame()
            assert f.reduced == ("key", 8), f"drag frame {k}: {f.reduced}"
            assert not f.settled
        settled = s.frame()  # no edit since: the settle, at full resolution
        assert settled.reduced is None and settled.settled
        assert settled.data == fresh_frame(server, with_light(RIG, "key", position=[2.2, 3, 3])).data
    # 0 turns the budget off: full-resolution frames only.
    with client.open("demo.exr", no_shadows=True, frame_budget_ms=0) as s:
        s.set_rig(RIG)
        s.frame()
        s.edit("key", intensity=21)
        assert s.frame().reduced is None


def test_a_frame_budget_out_of_range_is_refused_by_name(client):
    for bad in (-1.0, float("nan"), 1e9):
        with pytest.raises(relit.RelitError) as e:
            client.open("demo.exr", no_shadows=True, frame_budget_ms=bad)
        assert e.value.code == "BAD_INPUT" and "frame_budget_ms" in e.value.message, e.value


# -- light shaders ----------------------------------------------------------------------------

TINT_SHADER = """#pragma relit param colour tint = (1, 0.6, 0.3)
#pragma relit param float power = 2 range(0, 4)

vec3 light(Surface s, LightFrame f) {
    vec3 d = f.position - s.P;
    float dist = sqrt(dot(d, d));
    return f.color * params.tint * pow(dist, -params.power) * s.Kd * lambert(s, d / dist);
}
"""


def test_a_shader_light_is_edited_by_parameter_and_reloaded(server, session):
    (server.root / "lights").mkdir(exist_ok=True)
    path = server.root / "lights" / "py_tint.glsl"
    path.write_text(TINT_SHADER)
    rig = copy.deepcopy(RIG)
    rig["lights"].append({"name": "tinted", "type": "shader", "shader": "lights/py_tint.glsl",
                          "position": [-1, 2, 2], "intensity": 6})
    session.set_rig(rig)
    first = session.frame()
    session.set_params("tinted", power=1.0, tint=(0.2, 0.4, 1.0), ack=True)
    edited = session.frame()
    assert edited.data != first.data
    edited_rig = copy.deepcopy(rig)
    edited_rig["lights"][-1]["params"] = {"power": 1.0, "tint": [0.2, 0.4, 1.0]}
    assert edited.data == fresh_frame(server, edited_rig).data
    saved = next(l for l in session.get_rig()["lights"] if l["name"] == "tinted")
    assert saved["params"] == {"power": 1, "tint": [0.2, 0.4, 1]}
    with pytest.raises(relit.RelitError) as e:
        session.set_params("tinted", power=7, ack=True)
    assert e.value.code == "BAD_RIG" and "parameter power must lie in [0, 4], got 7" in str(e.value)
    # Back to its default, then the file fixed and loaded again: the frame changes.
    session.set_params("tinted", tint=None, ack=True)
    assert "tint" not in next(l for l in session.get_rig()["lights"] if l["name"] == "tinted")["params"]
    before = session.frame()
    path.write_text(TINT_SHADER.replace("(1, 0.6, 0.3)", "(0.1, 1, 0.1)"))
    loaded = session.load_shader("lights/py_tint.glsl")
    assert list(loaded.lights) == ["tinted"]
    assert [(p.name, p.type) for p in loaded.params] == [("tint", "colour"), ("power", "float")]
    assert session.frame().data != before.data
    path.write_text("vec3 light(Surface s, LightFrame f) {\n    return s.nope;\n}\n")
    with pytest.raises(relit.RelitError) as e:
        session.load_shader("lights/py_tint.glsl")
    assert e.value.code == "BAD_RIG" and "lights/py_tint.glsl:2:" in str(e.value)
