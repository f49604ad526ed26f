"""Recordings: MP4/GIF written and read back, `lsrc record` (atomic outputs), Gymnasium's
RecordVideo, and MCAP files read back with the mcap reader (topics, schemas, counts,
values), from an episode and from a real-format scout log."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lsrc_env  # noqa: F401  (registers the Gymnasium views)
from lsrc_env import scout_rover_v0
from lsrc_env.cli import main
from lsrc_env.env.render import FrameRenderer, map_layers
from lsrc_env.record.video import VideoWriter

imageio = pytest.importorskip("imageio.v2")
pytest.importorskip("imageio_ffmpeg")

SMALL = {"scenario": {"name": "ames_lhs1"}}


def episode_frames(n: int, seed: int = 0) -> list[np.ndarray]:
    env = scout_rover_v0.parallel_env(SMALL)
    env.reset(seed=seed)
    renderer, rng, frames = FrameRenderer(), np.random.default_rng(seed), []
    for _ in range(n):
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        frames.append(renderer.render(env.core))
    return frames


def read_mcap(path: Path) -> tuple[dict, dict[str, list]]:
    """``({topic: (schema name, encoding, count)}, {topic: [decoded messages]})``."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        topics = {ch.topic: (summary.schemas[ch.schema_id].name, ch.message_encoding,
                             counts[cid]) for cid, ch in summary.channels.items()}
        messages: dict[str, list] = {}
        for _, channel, _, msg in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append(msg)
    return topics, messages


def grid_values(msg) -> np.ndarray:
    assert len(msg.fields) == 1 and msg.cell_stride == 4
    rows = len(msg.data) // msg.row_stride
    return np.frombuffer(msg.data, dtype="<f4").reshape(rows, msg.column_count)


def cloud_columns(msg) -> dict[str, np.ndarray]:
    data = np.frombuffer(msg.data, dtype="<f4").reshape(-1, msg.point_stride // 4)
    return {f.name: data[:, f.offset // 4] for f in msg.fields}


# ---------------------------------------------------------------- video files
@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_video_written_and_read_back(tmp_path, suffix):
    from lsrc_env.record import VideoWriter

    frames = episode_frames(6)
    path = tmp_path / f"clip{suffix}"
    with VideoWriter(path, fps=2.0) as video:
        for f in frames:
            video.append(f)
    assert video.frames == 6
    back = [np.asarray(f)[..., :3] for f in imageio.mimread(path, memtest=False)]
    assert len(back) == 6 and back[0].shape == frames[0].shape
    # Lossy (H.264, 256-colour GIF), but each frame is its own, in order.
    errors = [[np.abs(b.astype(int) - f.astype(int)).mean() for f in frames] for b in back]
    assert all(int(np.argmin(e)) == i and e[i] < 6.0 for i, e in enumerate(errors))
    if suffix == ".mp4":
        assert imageio.get_reader(path).get_meta_data()["fps"] == pytest.approx(2.0)
    else:
        from PIL import Image

        with Image.open(path) as gif:
            assert gif.info["duration"] == 500 and gif.info["loop"] == 0


def test_video_writer_refuses_bad_arguments(tmp_path):
    from lsrc_env.record import VideoWriter

    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        VideoWriter(tmp_path / "x.avi", 2.0)
    with pytest.raises(ValueError, match="fps"):
        VideoWriter(tmp_path / "x.gif", 0.0)
    video = VideoWriter(tmp_path / "x.gif", 2.0)
    video.append(np.zeros((32, 48, 3), np.uint8))
    with pytest.raises(ValueError, match="frame 1 has shape"):
        video.append(np.zeros((32, 32, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        video.append(np.zeros((32, 48, 3), np.float32))


# ---------------------------------------------------------------- Gymnasium RecordVideo
def test_record_video_wrapper_on_scout_coverage(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make("lsrc/ScoutCoverage-v0", config=SMALL, render_mode="rgb_array",
                   max_episode_steps=8)
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.close()
    videos = sorted(tmp_path.glob("*.mp4"))
    assert len(videos) == 1
    reader = imageio.get_reader(videos[0])
    assert reader.count_frames() == 9  # reset + 8 steps
    assert reader.get_meta_data()["fps"] == pytest.approx(2.0)  # sim time: 1 / 0.5 s


class _ImageSequenceClip:
    """moviepy's ``ImageSequenceClip`` as ``RecordVideo`` uses it (frames, fps, then
    ``write_videofile``), writing through :class:`VideoWriter`: the wrapper runs where
    moviepy is not installed (it is not a dependency of the package)."""

    def __init__(self, frames: list, fps: float) -> None:
        self.frames, self.fps = list(frames), fps

    def write_videofile(self, path: str, logger=None) -> None:
        with VideoWriter(path, self.fps) as video:
            for frame in self.frames:
                video.append(frame)


def test_record_video_wrapper_with_every_frame_at_sim_time(tmp_path, monkeypatch):
    """Gymnasium's RecordVideo over the env, moviepy's clip replaced by the project's
    writer: what the wrapper gathers from ``render()`` (one frame at reset, one per step,
    including right after reset with a running prior) plays at the env's sim time."""
    import sys
    import types

    from gymnasium.wrappers import RecordVideo

    clip = types.ModuleType("moviepy.video.io.ImageSequenceClip")
    clip.ImageSequenceClip = _ImageSequenceClip
    for name in ("moviepy", "moviepy.video", "moviepy.video.io"):
        monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
    monkeypatch.setitem(sys.modules, "moviepy.video.io.ImageSequenceClip", clip)
    env = gym.make("lsrc/ScoutCoverage-v0", config="white_sands", render_mode="rgb_array",
                   max_episode_steps=6)
    assert env.unwrapped.core.cfg.map.prior_mean == "running"
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: True,
                      disable_logger=True)
    env.reset(seed=0)
    frames = [env.render()]
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        frames.append(env.render())
        done = terminated or truncated
    env.close()
    (video,) = sorted((tmp_path / "videos").glob("*.mp4"))
    reader = imageio.get_reader(video)
    assert reader.count_frames() == len(frames) == 7  # reset + 6 steps
    assert reader.get_meta_data()["fps"] == pytest.approx(2.0)  # 1 / dt_s (0.5 s)
    last = reader.get_data(6)
    assert last.shape == frames[-1].shape
    assert np.abs(last.astype(int) - frames[-1]).mean() < 4.0  # H.264 at crf 20
    assert np.abs(last.astype(int) - frames[0]).mean() > np.abs(
        last.astype(int) - frames[-1]).mean()  # the frames are the episode's, in order


# ---------------------------------------------------------------- lsrc record
def test_lsrc_record_writes_video_and_mcap(tmp_path, capsys):
    pytest.importorskip("mcap_protobuf")
    out, mcap = tmp_path / "ep.mp4", tmp_path / "ep.mcap"
    assert main(["record", "--config", "ames_lhs1", "--steps", "12", "--speed", "4",
                 "--agents", "random", "--out", str(out), "--mcap", str(mcap)]) == 0
    printed = capsys.readouterr().out
    assert "12 steps" in printed and "13 frames at 8 frames/s" in printed
    reader = imageio.get_reader(out)
    assert reader.count_frames() == 13 and reader.get_meta_data()["fps"] == pytest.approx(8.0)
    topics, _ = read_mcap(mcap)
    assert topics["/tf"] == ("foxglove.FrameTransform", "protobuf", 13 * 2)
    assert topics["/pose/rover_0"][2] == 13
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ep.mcap", "ep.mp4"]


def test_lsrc_record_outputs_land_together_or_not_at_all(tmp_path, monkeypatch):
    import lsrc_env.record as record

    real = record.run_episode

    def fails_midway(*args, **kwargs):
        real(*args, **{**kwargs, "max_steps": 3})  # frames and messages are written ...
        raise RuntimeError("disk full")  # ... then the episode fails

    monkeypatch.setattr(record, "run_episode", fails_midway)
    (tmp_path / "old.gif").write_bytes(b"previous")
    with pytest.raises(RuntimeError, match="disk full"):
        main(["record", "--config", "ames_lhs1", "--out", str(tmp_path / "old.gif"),
              "--mcap", str(tmp_path / "new.mcap")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.gif"]
    assert (tmp_path / "old.gif").read_bytes() == b"previous"


def test_lsrc_record_usage_errors(tmp_path, capsys):
    assert main(["record", "--steps", "3"]) == 2
    assert "nothing to write" in capsys.readouterr().err
    assert main(["record", "--out", str(tmp_path / "x.avi")]) == 2
    assert "must end in .mp4 or .gif" in capsys.readouterr().err
    assert main(["record", "--from-log", "log.csv", "--out", str(tmp_path / "x.mp4")]) == 2
    assert "--from-log writes MCAP only" in capsys.readouterr().err


def test_scripted_episode_scouts_then_drives_to_the_targets():
    from lsrc_env.record import run_episode

    class Plans:
        def __init__(self):
            self.plans, self.states = [], 0

        def write_state(self, core):
            self.states += 1

        def write_plan(self, agent, xy_m, t_s):
            self.plans.append((agent, len(xy_m), t_s))

        def finish(self, core):
            self.core = core

    rec = Plans()
    config = {**SMALL, "mission": {"scout_region": [0.25, 3.75, 0.25, 5.75],
                                   "lane_spacing_m": 1.0}}
    endings = []
    for seed in (1, 2):
        rec = Plans()
        summary = run_episode(config, seed=seed, agents="scripted", recorders=(rec,))
        assert summary.ended in ("finished", "stalled")
        assert rec.states == summary.steps + 2  # reset, every step, the goals assigned
        assert [p[0] for p in rec.plans[:2]] == ["scout_0", "rover_0"]
        assert rec.plans[1][2] > rec.plans[0][2]  # the rover planned after the scouting
        rover = summary.rovers["rover_0"]
        done = rover["stuck"] or rover["goals_reached"] == rover["goals_total"]
        # A rover that is neither done nor immobilised was left by its plan: said so.
        assert done == (summary.ended == "finished")
        assert summary.footsteps == rec.core.episode.mapper.n_measurements > 0
        endings.append(summary.ended)
    # Both endings occur (the potential field stalls on seed 2's Ames cells).
    assert sorted(endings) == ["finished", "stalled"]


# ---------------------------------------------------------------- MCAP from an episode
def test_mcap_of_an_episode_reads_back_with_its_values(tmp_path):
    pytest.importorskip("mcap_protobuf")
    from lsrc_env.record import FoxgloveRecorder

    env = scout_rover_v0.parallel_env(SMALL, overrides={"map": {"prior_mean": "running"}})
    env.reset(seed=4)
    core = env.core
    path = tmp_path / "ep.mcap"
    rng = np.random.default_rng(4)
    steps = 16
    with open(path, "wb") as fh:
        rec = FoxgloveRecorder(fh, map_period_s=2.0)
        rec.write_state(core)  # right after reset: no footsteps, NaN mean
        for _ in range(steps):
            env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
            rec.write_state(core)
        rec.write_plan("rover_0", np.array([[0.5, 0.5], [1.0, 2.0], [2.0, 4.0]]), core.episode.t_s)
        rec.finish(core)
    topics, msgs = read_mcap(path)
    map_writes = len(msgs["/map/mean_ncm3"])
    # Maps every 2 s of sim time (dt 0.5 s: every 4th state) and once at the end.
    assert map_writes == len(range(0, steps + 1, 4)) + (steps % 4 != 0)
    expected = {
        "/tf": ("foxglove.FrameTransform", (steps + 1) * 2),
        "/pose/scout_0": ("foxglove.PoseInFrame", steps + 1),
        "/pose/rover_0": ("foxglove.PoseInFrame", steps + 1),
        "/truth/alpha_ncm3": ("foxglove.Grid", 1),
        "/map/mean_ncm3": ("foxglove.Grid", map_writes),
        "/map/std_ncm3": ("foxglove.Grid", map_writes),
        "/map/fitness": ("foxglove.Grid", map_writes),
        "/map/science": ("foxglove.Grid", map_writes),
        "/map/p_stuck/rover_0": ("foxglove.Grid", map_writes),
        "/footsteps": ("foxglove.PointCloud", map_writes),
        "/path/scout_0/driven": ("foxglove.PosesInFrame", map_writes),
        "/path/rover_0/driven": ("foxglove.PosesInFrame", map_writes),
        "/path/rover_0/planned": ("foxglove.PosesInFrame", 1),
        "/science/targets": ("foxglove.SceneUpdate", 1),
    }
    for topic, (schema, count) in expected.items():
        assert topics[topic] == (schema, "protobuf", count), topic
    assert topics["/scene/agents"][0] == "foxglove.SceneUpdate"

    # Poses: the last transforms are where the agents are, at the episode's time.
    last = {m.child_frame_id: m for m in msgs["/tf"][-2:]}
    for name, agent in (("scout_0", core.episode.scouts[0]), ("rover_0", core.episode.rovers[0])):
        tf = last[name]
        assert tf.parent_frame_id == "world"
        assert (tf.translation.x, tf.translation.y) == pytest.approx(tuple(agent.pos_m))
        assert tf.timestamp.ToNanoseconds() == round(core.episode.t_s * 1e9)
        assert tf.rotation.z**2 + tf.rotation.w**2 == pytest.approx(1.0)
    heading = core.episode.rovers[0].heading_rad
    assert 2 * math.atan2(last["rover_0"].rotation.z, last["rover_0"].rotation.w) \
        == pytest.approx(math.remainder(heading, 2 * math.pi), abs=1e-9)

    # Grids: placed at the map's corner, cells of the map's spacing, the layers' values.
    g = core.episode.grid
    maps = map_layers(core)
    first, final = msgs["/map/mean_ncm3"][0], msgs["/map/mean_ncm3"][-1]
    assert np.isnan(grid_values(first)).all()  # before the first footstep: no data
    assert final.column_count == g.shape[1] and grid_values(final).shape == g.shape
    assert (final.pose.position.x, final.pose.position.y) == pytest.approx(g.extent[::2])
    assert (final.cell_size.x, final.cell_size.y) == pytest.approx(g.spacing_m)
    assert final.fields[0].name == "alpha_ncm3"
    np.testing.assert_array_equal(grid_values(final), maps.mean.astype(np.float32))
    np.testing.assert_array_equal(grid_values(msgs["/map/std_ncm3"][-1]),
                                  maps.std.astype(np.float32))
    np.testing.assert_array_equal(grid_values(msgs["/map/p_stuck/rover_0"][-1]),
                                  maps.p_stuck[0].astype(np.float32))
    np.testing.assert_array_equal(grid_values(msgs["/truth/alpha_ncm3"][0]),
                                  core.episode.field.alpha_ncm3.astype(np.float32))

    # Footsteps: every mapped footstep with its alpha and R².
    cloud = cloud_columns(msgs["/footsteps"][-1])
    steps_log = core.episode.footsteps.table()
    assert len(cloud["x"]) == core.episode.mapper.n_measurements == len(steps_log["x_m"]) > 0
    for field, column in (("x", "x_m"), ("y", "y_m"), ("alpha_ncm3", "alpha_ncm3"),
                          ("r2", "r2")):
        np.testing.assert_array_equal(cloud[field], steps_log[column].astype(np.float32))
    assert len(cloud_columns(msgs["/footsteps"][0])["x"]) == 0

    # Paths: the driven path is the rover's log; the plan as given.
    driven = msgs["/path/rover_0/driven"][-1]
    log = core.rover_state("rover_0").log.table()
    np.testing.assert_allclose([(p.position.x, p.position.y) for p in driven.poses],
                               np.column_stack([log["x_m"], log["y_m"]]))
    planned = msgs["/path/rover_0/planned"][0]
    assert [(p.position.x, p.position.y) for p in planned.poses] == [(0.5, 0.5), (1.0, 2.0),
                                                                     (2.0, 4.0)]
    targets = msgs["/science/targets"][0].entities[0]
    np.testing.assert_allclose([(s.pose.position.x, s.pose.position.y)
                                for s in targets.spheres], core.episode.rovers[0].goals_xy)


# ---------------------------------------------------------------- MCAP from a scout log
def test_lsrc_record_from_log_writes_the_kriged_log(tmp_path, capsys):
    pytest.importorskip("mcap_protobuf")
    from lsrc_env.mapping.maps import MapGrid, StrengthMapper
    from lsrc_env.sensing.logs import read_measurement_log, write_scout_log

    rng = np.random.default_rng(1)
    n = 30
    xy = rng.uniform(0.0, 3.0, (n, 2))
    times = 1.7e9 + rng.permutation(n) * 4.0  # written out of time order
    log_path = tmp_path / "scout.csv"
    write_scout_log(log_path, xy, rng.uniform(50, 300, n), r2=rng.uniform(0.4, 1.0, n),
                    unix_time_s=times)
    mcap = tmp_path / "scout.mcap"
    assert main(["record", "--from-log", str(log_path), "--mcap", str(mcap),
                 "--resolution", "0.25", "--map-period-s", "40"]) == 0
    assert "30 footsteps (scout log, unix_time stamps)" in capsys.readouterr().out
    topics, msgs = read_mcap(mcap)
    assert topics["/tf"] == ("foxglove.FrameTransform", "protobuf", n)
    assert topics["/pose/scout"][2] == n
    # 30 footsteps 4 s apart (116 s): maps at 0, 40, 80 s and the last footstep.
    writes = [m.timestamp.ToNanoseconds() for m in msgs["/map/mean_ncm3"]]
    assert [round((t - writes[0]) / 1e9) for t in writes] == [0, 40, 80, 116]
    log = read_measurement_log(log_path)
    order = np.argsort(log.unix_time_s, kind="stable")
    tf_xy = [(m.translation.x, m.translation.y) for m in msgs["/tf"]]
    np.testing.assert_allclose(tf_xy, log.xy_m[order])  # in time order
    cloud = cloud_columns(msgs["/footsteps"][-1])
    np.testing.assert_array_equal(cloud["alpha_ncm3"], log.alpha_ncm3[order].astype(np.float32))
    np.testing.assert_array_equal(cloud["r2"], log.r2[order].astype(np.float32))
    # The final maps are the log kriged at once (the same exact posterior).
    xmin, ymin = log.xy_m.min(axis=0)
    xmax, ymax = log.xy_m.max(axis=0)
    mapper = StrengthMapper(MapGrid.from_extent(xmin, xmax, ymin, ymax, 0.25),
                            prior_mean=float(np.mean(log.alpha_ncm3)))
    mapper.add_measurements(log.xy_m, log.alpha_ncm3, log.r2)
    np.testing.assert_allclose(grid_values(msgs["/map/mean_ncm3"][-1]), mapper.mean_map(),
                               rtol=1e-5)
    np.testing.assert_allclose(grid_values(msgs["/map/fitness"][-1]), mapper.fitness_map(),
                               rtol=1e-5, atol=1e-6)
