"""Render-farm jobs end to end: submitted, watched, waited for, refused, cancelled and listed on
a real ``relit serve`` (conftest.py's ``shot`` fixture: four per-frame caches and an animated
rig in the server's root)."""
import json

import numpy as np
import pytest

import relit
from relit.png import decode_png

from conftest import HEIGHT, SHOT_FRAMES, WIDTH

#: Long enough for a few 96 x 40 frames on lavapipe on a busy two-core machine.
JOB_TIMEOUT = 120.0


def submit(client: relit.Client, out: str, frames: str = f"1-{SHOT_FRAMES}", **kw) -> relit.Job:
    """A job on the shot's caches and animated rig, writing ``out/f.####.png`` (no shadows: quick)."""
    args = {"no_shadows": True, "name": f"pytest {out}", **kw}
    return client.submit_job(frames, "shot.####.exr", "anim.json", f"{out}/f.####.png", **args)


def test_a_job_renders_every_frame_of_the_animated_rig(shot, client):
    job = submit(client, "jobs-render")
    assert (job.state, job.frames_total, job.frames_done, job.outputs) == ("JOB_QUEUED", SHOT_FRAMES, 0, ())
    assert job.name == "pytest jobs-render" and job.spec.frames == "1-4" and not job.ended

    updates = list(client.watch_job(job.id, timeout=JOB_TIMEOUT))
    assert updates, "a watch yields the job's state at least once"
    assert all(u.id == job.id for u in updates)
    assert [u.frames_done for u in updates] == sorted(u.frames_done for u in updates), "progress only grows"
    assert not any(u.ended for u in updates[:-1])
    final = updates[-1]
    assert final.done and final.error == "" and final.frames_done == SHOT_FRAMES and final.seconds > 0
    assert sorted(o.frame for o in final.outputs) == list(range(1, SHOT_FRAMES + 1))
    assert not any(o.skipped for o in final.outputs)

    images = {}
    for o in final.outputs:
        assert o.output == f"jobs-render/f.{o.frame:04d}.png"
        images[o.frame] = decode_png((shot.root / o.output).read_bytes())
        assert images[o.frame].shape == (HEIGHT, WIDTH, 4)
    # The key ramps from frame 1 to 3, then holds (conftest.ANIMATED_RIG).
    assert not np.array_equal(images[1], images[2]) and not np.array_equal(images[2], images[3])
    assert images[3].mean() > images[1].mean(), "a brighter key by frame 3"
    assert np.array_equal(images[3], images[4]), "after the last key the rig holds"

    # Waiting for a job that has ended returns its final state at once; so does the list.
    assert client.wait_job(job.id, timeout=JOB_TIMEOUT) == final
    assert client.job(job.id) == final


def test_skip_existing_keeps_the_frames_already_written(shot, client):
    first = client.wait_job(submit(client, "jobs-skip", frames="1-2").id, timeout=JOB_TIMEOUT)
    assert first.done
    stamps = {o.frame: (shot.root / o.output).stat().st_mtime_ns for o in first.outputs}
    again = client.wait_job(submit(client, "jobs-skip", frames="1-3", skip_existing=True).id, timeout=JOB_TIMEOUT)
    assert again.done and again.frames_done == 3
    assert {o.frame: o.skipped for o in again.outputs} == {1: True, 2: True, 3: False}
    assert {f: (shot.root / f"jobs-skip/f.{f:04d}.png").stat().st_mtime_ns for f in stamps} == stamps


@pytest.mark.parametrize(
    "change, code, words",
    [
        ({"frames": "3-1"}, "BAD_INPUT", "frames"),
        ({"cache": "../shot.####.exr"}, "PATH", "relative path under the server's root"),
        ({"output": "../out/f.####.png"}, "PATH", "relative path under the server's root"),
        ({"frames": "1-5"}, "PATH", "frame 5: cache"),
        ({"output": "jobs-refused/f.png"}, "BAD_INPUT", "frame number"),
        ({"output": "jobs-refused/f.####.tif"}, "BAD_INPUT", ".png or .exr"),
        ({"rig": "nope.json"}, "PATH", "nope.json"),
    ],
)
def test_a_refused_job_names_the_problem(shot, client, change, code, words):
    args = {"frames": "1-4", "cache": "shot.####.exr", "rig": "anim.json", "output": "jobs-refused/f.####.png", **change}
    with pytest.raises(relit.RelitError) as e:
        client.submit_job(args.pop("frames"), args.pop("cache"), args.pop("rig"), args.pop("output"), no_shadows=True)
    assert e.value.code == code and words in e.value.message, e.value


def test_a_rig_refused_at_a_frame_is_bad_rig(shot, client):
    bad = {"relit_rig": 1, "lights": [{"name": "k", "type": "omni", "position": [0, 1, 0], "intensity": {"keys": [[1, 5], [3, -1]]}}]}
    (shot.root / "jobs-bad-rig.json").write_text(json.dumps(bad))
    with pytest.raises(relit.RelitError) as e:
        client.submit_job("1-4", "shot.####.exr", "jobs-bad-rig.json", "jobs-refused/f.####.png", no_shadows=True)
    assert e.value.code == "BAD_RIG" and "intensity" in e.value.message, e.value


def test_a_job_queued_behind_another_is_cancelled_before_it_starts(shot, client):
    first = submit(client, "jobs-first")
    second = submit(client, "jobs-second")
    assert second.id > first.id and second.state == "JOB_QUEUED"
    client.cancel_job(second.id)
    done = client.wait_job(first.id, timeout=JOB_TIMEOUT)
    assert done.done and done.frames_done == SHOT_FRAMES
    cancelled = client.wait_job(second.id, timeout=JOB_TIMEOUT)
    assert cancelled.state == "JOB_CANCELLED" and cancelled.ended and not cancelled.done
    assert cancelled.frames_done == 0 and not (shot.root / "jobs-second").exists()

    # Listed oldest first, with every other test's jobs of this server around them.
    jobs = client.jobs()
    ids = [j.id for j in jobs]
    assert ids == sorted(ids) and ids.index(first.id) < ids.index(second.id)
    assert {j.id: j.state for j in jobs if j.id in (first.id, second.id)} == {first.id: "JOB_DONE", second.id: "JOB_CANCELLED"}
    assert len(client.job(first.id).outputs) == SHOT_FRAMES

    with pytest.raises(relit.RelitError) as e:
        client.cancel_job(second.id)
    assert e.value.code == "BAD_INPUT" and "already ended" in e.value.message
    with pytest.raises(relit.RelitError) as e:
        client.cancel_job(10**9)
    assert e.value.code == "BAD_INPUT"
    with pytest.raises(relit.RelitError) as e:
        client.watch_job(10**9)
    assert e.value.code == "BAD_INPUT"


def test_a_job_is_watched_from_a_second_connection_that_makes_other_calls(shot, client):
    job = submit(client, "jobs-two-connections")
    with relit.connect(shot.address, client="pytest-watcher") as other:
        with other.watch_job(job.id, timeout=JOB_TIMEOUT) as updates:
            seen = []
            for u in updates:
                seen.append(u)
                # A call on the watching connection while updates come in gets its own reply.
                # (No session frames here: jobs wait while interactive sessions work.)
                assert other.job(job.id).frames_done >= u.frames_done
        assert seen[-1].done
    assert client.wait_job(job.id, timeout=JOB_TIMEOUT).done


def test_a_job_belongs_to_its_submitter(shot, client):
    job = submit(client, "jobs-owner", frames="1")
    # The shot's server has no tokens: every client is the one identity "local".
    assert job.owner == "local" and client.job(job.id).owner == "local"
    assert client.wait_job(job.id, timeout=JOB_TIMEOUT).owner == "local"


def test_an_output_never_writes_over_an_input_nor_a_file_no_job_wrote_unless_told(shot, client):
    with pytest.raises(relit.RelitError) as e:
        client.submit_job("1-4", "shot.####.exr", "anim.json", "shot.####.exr", no_shadows=True, overwrite=True)
    assert e.value.code == "BAD_INPUT" and "shot.0001.exr" in e.value.message and "cache" in e.value.message, e.value

    (shot.root / "jobs-overwrite").mkdir()
    theirs = shot.root / "jobs-overwrite" / "f.0002.png"
    theirs.write_bytes(b"a TD's file")
    with pytest.raises(relit.RelitError) as e:
        submit(client, "jobs-overwrite", frames="1-2")
    assert e.value.code == "BAD_INPUT" and "jobs-overwrite/f.0002.png" in e.value.message, e.value
    assert "no relit job wrote it" in e.value.message and theirs.read_bytes() == b"a TD's file"

    done = client.wait_job(submit(client, "jobs-overwrite", frames="1-2", overwrite=True).id, timeout=JOB_TIMEOUT)
    assert done.done and done.spec.overwrite and done.frames_done == 2
    assert decode_png(theirs.read_bytes()).shape == (HEIGHT, WIDTH, 4)
    # What a job wrote, a later job may write again without overwrite.
    assert client.wait_job(submit(client, "jobs-overwrite", frames="1-2").id, timeout=JOB_TIMEOUT).done
