"""PursuitEnv: Gymnasium/SB3 compliance, determinism, isolation, truth, reward, termination."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import cuav_env  # noqa: F401
from cuav_env.config import EnvConfig, RewardConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.envs.rewards import pursuit_reward
from cuav_env.envs.spaces import OBS_INDEX, OBS_NAMES, unscale_observation
from cuav_env.estimation import world_to_heading


@pytest.fixture
def env():
    e = PursuitEnv()
    yield e
    e.close()


def test_gymnasium_env_checker_passes_without_warnings():
    from gymnasium.utils.env_checker import check_env

    e = gym.make("CUAVPursuit-v0", render_mode="rgb_array", render_size=(160, 90)).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e, skip_render_check=False)
    e.close()
    assert [str(w.message) for w in caught] == []


def test_sb3_env_checker_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env

    e = PursuitEnv()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e, warn=True)
    e.close()
    assert [str(w.message) for w in caught] == []


def _rollout(env: gym.Env, seed: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(123)
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        observations.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(observations), np.array(rewards)


def test_seeded_reset_reproduces_300_steps_bit_for_bit(env):
    o1, r1 = _rollout(env, 7, 300)
    _rollout(env, 99, 120)  # another episode in between must not leak into the next
    o2, r2 = _rollout(env, 7, 300)
    assert len(r1) == 300
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = _rollout(env, 8, 10)
    assert not np.array_equal(o1[:11], o3)  # another seed, another episode


def test_two_envs_in_one_process_do_not_interfere():
    alone = PursuitEnv()
    ref_obs, ref_rew = _rollout(alone, 3, 150)
    alone.close()
    a, b = PursuitEnv(), PursuitEnv(target={"model": "fpv", "payload": "hanging"})
    rng = np.random.default_rng(123)
    oa, _ = a.reset(seed=3)
    b.reset(seed=11)
    got_obs, got_rew = [oa], []
    for _ in range(150):
        act = rng.uniform(-1, 1, 4).astype(np.float32)
        oa, ra, *_ = a.step(act)
        b.step(-act)  # interleaved, different actions and bodies
        got_obs.append(oa)
        got_rew.append(ra)
    a.close()
    b.close()
    assert np.array_equal(np.array(got_obs), ref_obs) and np.array_equal(np.array(got_rew), ref_rew)


def test_observation_layout_and_info(env):
    obs, info = env.reset(seed=0)
    assert env.obs_fields == OBS_NAMES and obs.shape == (len(OBS_NAMES),) and obs.dtype == np.float32
    truth = info["truth"]
    for key in ("observer_position", "target_position", "distance", "azimuth_deg", "elevation_deg", "box",
                "payload", "model", "in_view"):
        assert key in truth
    phys = unscale_observation(obs)
    rel = np.subtract(truth["target_position"], truth["observer_position"])
    assert math.hypot(phys["target_pos_fwd"], phys["target_pos_left"]) == pytest.approx(math.hypot(*rel[:2]), rel=1e-4)
    assert phys["target_pos_up"] == pytest.approx(rel[2], abs=1e-3)
    assert phys["own_altitude"] == pytest.approx(truth["observer_position"][2], abs=1e-3)
    assert phys["target_in_view"] == (1.0 if truth["in_view"] else 0.0)


def test_truth_box_contains_the_rendered_target(env):
    """The projected box agrees with what TinyRenderer draws (same intrinsics)."""
    env.reset(seed=1, options={"observer_start": (0, 0, 30, 0.0), "target_start": (18, 3, 31, 0.5)})
    truth = env.truth
    assert truth.box is not None
    x0, y0, x1, y1 = truth.box
    margin = 8
    roi = (int(x0) - margin, int(y0) - margin, int(math.ceil(x1)) + margin, int(math.ceil(y1)) + margin)
    frame = env.camera.render_roi(env.camera_pose, roi)
    ys, xs = np.nonzero(frame.seg == env.target.body_id)
    assert len(xs) > 50
    # every drawn target pixel lies in the box (within a pixel), and the box is not loose
    assert xs.min() + roi[0] >= x0 - 1 and xs.max() + roi[0] + 1 <= x1 + 1
    assert ys.min() + roi[1] >= y0 - 1 and ys.max() + roi[1] + 1 <= y1 + 1
    drawn_w, drawn_h = xs.max() - xs.min() + 1, ys.max() - ys.min() + 1
    assert drawn_w > 0.6 * (x1 - x0) and drawn_h > 0.5 * (y1 - y0)
    # angles agree with the box centre through the pinhole model
    k = env.camera.intrinsics
    az = math.atan((0.5 * (x0 + x1) - k.cx) / k.fx)
    assert math.degrees(az) == pytest.approx(math.degrees(truth.azimuth), abs=1.0)


def test_render_returns_rgb_uint8_for_both_views():
    for view in ("onboard", "chase"):
        e = PursuitEnv(render_mode="rgb_array", render_view=view, render_size=(160, 90))
        e.reset(seed=0)
        e.step(np.zeros(4, dtype=np.float32))
        img = e.render()
        e.close()
        assert img.shape == (90, 160, 3) and img.dtype == np.uint8
        assert img.std() > 5  # sky, ground and overlays: not a blank image


def test_reward_terms():
    cfg = RewardConfig()
    best, terms = pursuit_reward(cfg, in_view=True, box_u=0.0, box_v=0.0, distance=25.0, action=(0, 0, 0, 0),
                                 prev_action=(0, 0, 0, 0), crashed=False)
    assert best == pytest.approx(2.0) and terms["crash"] == 0.0
    far, _ = pursuit_reward(cfg, in_view=True, box_u=0.0, box_v=0.0, distance=60.0, action=(0, 0, 0, 0),
                            prev_action=(0, 0, 0, 0), crashed=False)
    assert far == pytest.approx(1.0 + math.exp(-4.0))
    off_centre, _ = pursuit_reward(cfg, in_view=True, box_u=0.8, box_v=0.0, distance=25.0, action=(0, 0, 0, 0),
                                   prev_action=(0, 0, 0, 0), crashed=False)
    jerky, _ = pursuit_reward(cfg, in_view=True, box_u=0.0, box_v=0.0, distance=25.0, action=(1, -1, 1, -1),
                              prev_action=(-1, 1, -1, 1), crashed=False)
    crash, _ = pursuit_reward(cfg, in_view=False, box_u=0, box_v=0, distance=25.0, action=(0, 0, 0, 0),
                              prev_action=(0, 0, 0, 0), crashed=True)
    assert off_centre < best and jerky == pytest.approx(best - 0.4) and crash == pytest.approx(1.0 - 100.0)


def test_crash_into_ground_terminates_with_penalty():
    e = PursuitEnv(observer={"start_altitude": 6.0})
    e.reset(seed=0)
    for _ in range(300):
        obs, r, term, trunc, info = e.step(np.array([0.0, 0.0, -1.0, 0.0], dtype=np.float32))
        if term:
            break
    e.close()
    assert term and info["crash"] == "ground" and info["reward_terms"]["crash"] == -100.0 and not info["lost"]


def test_the_crash_penalty_is_charged_once_and_a_closed_env_says_so():
    e = PursuitEnv(observer={"start_altitude": 6.0})
    e.reset(seed=0)
    charged = []
    for _ in range(300):
        *_, term, _, info = e.step(np.array([0.0, 0.0, -1.0, 0.0], dtype=np.float32))
        charged.append(info["reward_terms"]["crash"])
        if term:
            break
    for _ in range(3):  # stepping on past the crash (Gymnasium leaves it undefined): no second charge
        *_, term, _, info = e.step(np.zeros(4, dtype=np.float32))
        charged.append(info["reward_terms"]["crash"])
    assert term and charged.count(-100.0) == 1 and charged[-1] == 0.0
    e.close()
    with pytest.raises(ValueError, match="reset: this env was closed; make a new one"):
        e.reset(seed=0)
    with pytest.raises(ValueError, match="step: this env was closed"):
        e.step(np.zeros(4, dtype=np.float32))


@pytest.mark.parametrize("timeout_s", [1.0, 11.0])  # 11 s: longer than the observation's 10 s cap
def test_lost_target_timeout_terminates(timeout_s):
    e = PursuitEnv(lost_timeout_s=timeout_s, world="flat")
    e.reset(seed=0, options={"observer_start": (0, 0, 30, 0.0), "target_start": (-30, 0, 30, 0.0)})  # behind
    steps = 0
    term = False
    while not term and steps < 30 * timeout_s + 30:
        _, _, term, trunc, info = e.step(np.zeros(4, dtype=np.float32))
        steps += 1
    e.close()
    assert term and info["crash"] is None and info["lost"] and abs(steps - 30 * timeout_s) <= 2  # at 30 Hz


def test_time_limit_truncates():
    e = gym.make("CUAVPursuit-v0", max_episode_steps=20)
    e.reset(seed=0)
    flags = [e.step(np.zeros(4, dtype=np.float32))[2:4] for _ in range(20)]
    e.close()
    assert flags[-1] == (False, True) and not any(t for pair in flags[:-1] for t in pair)
    assert gym.spec("CUAVPursuit-v0").max_episode_steps == 1800  # 60 s at 30 Hz by default


def test_action_moves_the_observer_in_its_heading_frame(env):
    env.reset(seed=0, options={"observer_start": (0, 0, 30, math.pi / 2), "target_start": (0, 25, 30, 0.0)})
    for _ in range(60):  # 2 s of "forward" while facing north
        obs, *_ = env.step(np.array([0.5, 0.0, 0.0, 0.0], dtype=np.float32))
    vel = env.truth.observer.velocity
    assert vel[1] > 8.0 and abs(vel[0]) < 0.5  # north at ~0.5 x 22 m/s
    assert obs[OBS_INDEX["own_vel_fwd"]] * 20.0 == pytest.approx(vel[1], abs=0.3)


def test_bad_actions_and_options_are_rejected(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: .* expected 4 finite values"):
        env.step(np.array([np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match=r"action: .* expected 4 finite values"):
        env.step(np.zeros((2, 2)))  # four numbers, but not an action
    env.step(np.zeros((1, 4)))  # a batch of one is one action
    with pytest.raises(ValueError, match=r"reset options: \['teleport'\] not allowed"):
        env.reset(options={"teleport": True})
    with pytest.raises(ValueError, match=r"reset options.target_start: .* expected \(x, y, z, yaw\)"):
        env.reset(options={"target_start": (1, 2)})
    with pytest.raises(ValueError, match="either config or keyword"):
        PursuitEnv(EnvConfig(), scenario="hover")
    with pytest.raises(ValueError, match="payload_weights: 'x.pt' is not allowed with perception='classical'"):
        PursuitEnv(perception="classical", payload_weights="x.pt")


def test_learned_mode_names_the_weights_option_it_could_not_load(tmp_path):
    with pytest.raises(ValueError, match=r"^distance_weights: '.*missing.pt' does not exist"):
        PursuitEnv(perception="learned", distance_weights=str(tmp_path / "missing.pt"))
    (tmp_path / "text.pt").write_text("not a checkpoint")
    with pytest.raises(ValueError, match=r"^payload_weights: .*text.pt"):
        PursuitEnv(perception="learned", payload_weights=str(tmp_path / "text.pt"))


def test_without_a_track_the_target_is_unknown_not_at_the_observer():
    e = PursuitEnv(perception="classical", world="flat")
    obs, info = e.reset(seed=0)  # nothing has been detected yet
    e.close()
    v = dict(zip(OBS_NAMES, obs.tolist(), strict=True))
    assert not info["estimate"]["has_track"] and v["target_has_track"] == 0.0
    assert all(v[f"target_{k}_std_{a}"] == 10.0 for k in ("pos", "vel") for a in ("fwd", "left", "up"))  # the clip
    oracle, _ = PursuitEnv().reset(seed=0)
    assert oracle[OBS_INDEX["target_pos_std_fwd"]] == 0.0 and oracle[OBS_INDEX["target_has_track"]] == 1.0


def test_trains_with_sb3_ppo_on_subprocess_vec_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env("cuav_env:CUAVPursuit-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                       env_kwargs={"scenario": "hover"})
    model = PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=256)
    obs = vec.reset()
    action, _ = model.predict(obs, deterministic=True)
    vec.close()
    assert model.num_timesteps >= 256 and action.shape == (2, 4)


@pytest.mark.parametrize("mode", ["image", "dict"])
def test_image_and_dict_observations_pass_the_checkers(mode):
    from gymnasium.utils.env_checker import check_env

    e = gym.make("CUAVPursuit-v0", obs_mode=mode, image_size=(64, 36), crop_size=32).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e)
    obs, _ = e.reset(seed=0)
    e.close()
    assert [str(w.message) for w in caught] == []
    if mode == "image":
        assert obs.shape == (36, 64, 3) and obs.dtype == np.uint8 and obs.std() > 3
    else:
        assert obs["vector"].shape == (len(OBS_NAMES),) and obs["crop"].shape == (32, 32, 3)
        assert obs["crop"].std() > 3  # the target is in view at reset: a real crop, not zeros


def test_weather_list_draws_one_per_episode_reproducibly():
    e = PursuitEnv(weather=["sunny", "rainy", "snowy", "foggy"])
    drawn = []
    for seed in range(12):
        e.reset(seed=seed)
        drawn.append(e.conditions.weather_name)
    again = []
    for seed in range(12):
        e.reset(seed=seed)
        again.append(e.conditions.weather_name)
    e.close()
    assert drawn == again and len(set(drawn)) >= 3


def test_record_episode_video_writes_one_mp4_per_episode(tmp_path):
    import imageio.v3 as iio

    from cuav_env.recording import RecordEpisodeVideo

    env = RecordEpisodeVideo(PursuitEnv(render_mode="rgb_array", render_size=(96, 64)), tmp_path, every=2)
    for _ in range(3):
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.zeros(4, dtype=np.float32))
    env.close()
    files = sorted(p.name for p in tmp_path.glob("*.mp4"))
    assert files == ["episode_0000.mp4", "episode_0002.mp4"]
    assert iio.imread(tmp_path / files[0]).shape[0] == 6  # the reset frame and five steps
    with pytest.raises(ValueError, match="render_mode"):
        RecordEpisodeVideo(PursuitEnv(), tmp_path)


def test_world_list_draws_one_per_episode_and_builds_each_once():
    e = PursuitEnv(world=["flat", "blocks"])
    seen, ids = [], {}
    for seed in range(8):
        e.reset(seed=seed)
        seen.append(e.stage.name)
        ids.setdefault(e.stage.name, e.target.body_id)
        assert ids[e.stage.name] == e.target.body_id  # reset moves bodies, never rebuilds
        e.step(np.zeros(4, dtype=np.float32))
    again = []
    for seed in range(8):
        e.reset(seed=seed)
        again.append(e.stage.name)
    e.close()
    assert set(seen) == {"flat", "blocks"} and seen == again


def test_in_sensor_modes_the_own_state_is_the_navigations_in_the_targets_frame():
    from policies.scripted import PurePursuit

    e = PursuitEnv(perception="classical", world="flat")
    obs, _ = e.reset(seed=0)
    policy = PurePursuit()
    for _ in range(90):
        obs, *_, info = e.step(policy(obs))
    est, truth = e.estimate, e.truth
    e.close()
    v = unscale_observation(obs)
    own = [v[f"own_vel_{a}"] for a in ("fwd", "left", "up")]
    assert est.has_track and own == pytest.approx(list(est.own_vel_heading), abs=1e-4)
    true_own = world_to_heading(truth.observer.velocity, truth.observer_yaw)
    assert own != pytest.approx(list(true_own), abs=1e-6) and own == pytest.approx(list(true_own), abs=1.0)
    assert v["own_roll"] == pytest.approx(est.own_roll, abs=1e-6)
    # target velocity + own velocity is the tracker's target velocity, in one heading frame
    yaw = e.estimator.nav.interpolated(truth.t, t_now=truth.t).yaw
    tv = [v[f"target_vel_{a}"] + o for a, o in zip(("fwd", "left", "up"), own, strict=True)]
    assert tv == pytest.approx(list(world_to_heading(est.velocity_world, yaw)), abs=1e-3)
    oracle = PursuitEnv()
    obs, _ = oracle.reset(seed=0)
    t = oracle.truth
    oracle.close()
    assert unscale_observation(obs)["own_vel_fwd"] == pytest.approx(
        world_to_heading(t.observer.velocity, t.observer_yaw)[0], abs=1e-4)


def test_motion_blur_of_a_target_beside_the_lens_is_capped():
    """A target passing beside the lens projects thousands of pixels out; its image motion must not ask the
    renderer for a kernel that size (an intruder chase once asked for 120,000 px)."""
    from cuav_env.envs.onboard import MAX_MOTION_BLUR_PX, image_motion

    e = PursuitEnv(render_mode="rgb_array", render_size=(160, 90))
    e.reset(seed=0)
    pose = e.camera_pose
    ahead = pose.position + pose.rotation @ np.array([0.0, 0.0, 5.0])  # optical axis: +z
    beside = pose.position + pose.rotation @ np.array([4.0, 0.0, 0.55])  # just past the near plane, 4 m aside
    k = e.config.camera.exposure_s * e.config.control_hz
    _, uv = image_motion(e.camera, pose, tuple(ahead), None, k)
    (bx, by), _ = image_motion(e.camera, pose, tuple(beside), uv, k)
    assert math.hypot(bx, by) == pytest.approx(MAX_MOTION_BLUR_PX)
    assert bx > 0 and abs(by) < 1e-6 * abs(bx)  # the direction is kept
    e.close()
