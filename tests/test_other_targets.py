"""Other intruders beside the target (EnvConfig.other_targets): config, starts, flight, sensors, the
designation, figures and the command line."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import yaml

from cuav_cli.env_options import add_env_arguments, env_options, other_targets
from cuav_env.config import MAX_OTHER_TARGETS, ConfigError, EnvConfig, load_env_config
from cuav_env.envs.intruders import MIN_SEPARATION_M
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.estimation import OTHER_TARGET_ID0, TARGET_ID
from cuav_env.recording import EPISODE_COLUMNS, EpisodeLog
from cuav_env.scenarios.flight_plan import write_flight_plan
from policies.evaluate import run_episode
from policies.scripted import PurePursuit

ZERO = np.zeros(4, dtype=np.float32)


def test_config_takes_names_and_mappings_and_names_bad_ones():
    cfg = EnvConfig.from_dict({"other_targets": ["fpv", {"model": "inspire", "payload": "hanging"}]})
    assert [(t.model, t.payload) for t in cfg.other_targets] == [("fpv", "none"), ("inspire", "hanging")]
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    assert EnvConfig().other_targets == ()
    with pytest.raises(ConfigError, match=r"other_targets: 'fpv' is not allowed; give a list"):
        EnvConfig.from_dict({"other_targets": "fpv"})
    with pytest.raises(ConfigError, match=r"other_targets\[1\].model: 'dji'"):
        EnvConfig.from_dict({"other_targets": ["fpv", "dji"]})
    with pytest.raises(ConfigError, match=r"other_targets\[0\].payload"):
        EnvConfig.from_dict({"other_targets": [{"model": "fpv", "payload": "bomb"}]})
    with pytest.raises(ConfigError, match=rf"at most {MAX_OTHER_TARGETS}"):
        EnvConfig.from_dict({"other_targets": ["fpv"] * (MAX_OTHER_TARGETS + 1)})
    with pytest.raises(ConfigError, match=r"other_targets\[0\]: 3 is not allowed"):
        EnvConfig.from_dict({"other_targets": [3]})


def test_a_yaml_files_other_target_flight_plans_are_read_from_its_folder(tmp_path):
    a = np.array([[0.0, 0.0, 30.0], [50.0, 0.0, 30.0]])
    write_flight_plan(tmp_path / "plan.txt", {1: a, 2: a + [0.0, 40.0, 0.0]})
    (tmp_path / "env.yaml").write_text(yaml.safe_dump({
        "target": {"flight_plan": "plan.txt"},
        "other_targets": [{"model": "mavic", "flight_plan": "plan.txt", "flight_plan_curve": 2}]}))
    cfg = load_env_config(tmp_path / "env.yaml")
    assert cfg.other_targets[0].flight_plan == str(tmp_path / "plan.txt")
    env = PursuitEnv(cfg)
    _, info = env.reset(seed=0)
    # each flies its own curve from that curve's first point
    assert info["truth"]["target_position"][:2] == pytest.approx([0.0, 0.0], abs=0.01)
    assert info["other_targets"][0]["target_position"][:2] == pytest.approx([0.0, 40.0], abs=0.01)
    for _ in range(90):
        _, _, _, _, info = env.step(ZERO)
    assert info["other_targets"][0]["target_position"][0] > 5.0  # flying along its curve, east
    env.close()


def test_intruders_start_apart_fly_and_leave_the_targets_episode_as_it_was():
    alone = PursuitEnv(scenario="chase")
    crowd = PursuitEnv(scenario="chase", other_targets=["inspire", "mavic", "fpv"])
    for seed in (3, 4):
        _, info_a = alone.reset(seed=seed)
        _, info_c = crowd.reset(seed=seed)
        assert info_c["truth"]["target_position"] == info_a["truth"]["target_position"]
        others = info_c["other_targets"]
        assert [o["truth_id"] for o in others] == [OTHER_TARGET_ID0, OTHER_TARGET_ID0 + 1, OTHER_TARGET_ID0 + 2]
        assert [o["model"] for o in others] == ["inspire", "mavic", "fpv"]
        points = [info_c["truth"]["observer_position"], info_c["truth"]["target_position"],
                  *(o["target_position"] for o in others)]
        gaps = [np.linalg.norm(np.subtract(p, q)) for i, p in enumerate(points) for q in points[i + 1:]]
        assert min(gaps) >= MIN_SEPARATION_M / 2  # five drones in the chase preset's 20-40 m, +-20 deg cone
        # the first intruder has the most room: always the full separation
        assert min(np.linalg.norm(np.subtract(others[0]["target_position"], p)) for p in points[:2]) \
            >= MIN_SEPARATION_M
        starts = [o["target_position"] for o in others]
        for _ in range(60):
            _, _, _, _, info_a = alone.step(ZERO)
            _, _, _, _, info_c = crowd.step(ZERO)
        # the target flew the same path (its own stream); the intruders flew theirs
        assert info_c["truth"]["target_position"] == pytest.approx(info_a["truth"]["target_position"], abs=1e-9)
        moved = [np.linalg.norm(np.subtract(o["target_position"], s)) for o, s in zip(info_c["other_targets"],
                                                                                      starts, strict=True)]
        assert min(moved) > 1.0
    alone.close()
    crowd.close()


def test_every_sensor_sees_the_intruders_and_the_render_boxes_them():
    env = PursuitEnv(scenario="chase", perception="surrogate", other_targets=["phantom"], render_mode="rgb_array",
                     render_size=(320, 180))
    env.reset(seed=1000)
    camera_ids, radar_ids = set(), set()
    for _ in range(45):
        env.step(ZERO)
        inputs = env.estimator.last_inputs
        if inputs.frame is not None:
            camera_ids |= {d.truth_id for d in inputs.frame.detections}
        if inputs.radar is not None:
            radar_ids |= {m.truth_id for m in inputs.radar[1]}
    assert {TARGET_ID, OTHER_TARGET_ID0} <= camera_ids
    assert {TARGET_ID, OTHER_TARGET_ID0} <= radar_ids
    assert env.intruder_truths[0].in_view
    img = env.render()
    from cuav_env.envs.views import OTHER_TARGET_COLOR

    assert (np.abs(img.astype(int) - OTHER_TARGET_COLOR).sum(axis=2) < 60).sum() > 20
    env.close()


def test_the_designation_keeps_the_pipeline_on_the_target():
    """Seed 1001: two more Phantoms start 20-40 m from the observer; reporting the most-seen track follows one of
    them, the operator's designation keeps the target."""
    figures = {}
    for designate in (False, True):
        env = PursuitEnv(scenario="chase", perception="surrogate", other_targets=["phantom", "phantom"],
                         designate_target=designate)
        figures[designate] = run_episode(env, PurePursuit(), 1001, 240)
        env.close()
    assert figures[False]["other_target_fraction"] > 0.5
    assert figures[True]["other_target_fraction"] == 0.0
    assert figures[True]["wrong_track_fraction"] < 0.05
    assert figures[True]["position_rmse_m"] < 3.0 < figures[False]["position_rmse_m"]


def test_a_ground_camera_frame_carries_the_intruders():
    env = PursuitEnv(scenario="radar_cue", perception="surrogate", ground_camera="default", other_targets=["mavic"])
    env.reset(seed=2)
    frames = []
    for _ in range(12):
        env.step(ZERO)
        if env.ground_frame is not None:
            frames.append(env.ground_frame)
    assert frames and all(len(f.others) == 1 for f in frames)
    assert frames[-1].others[0].distance > 50.0
    env.close()


def test_the_estimator_refuses_truths_it_was_not_built_for():
    env = PursuitEnv(perception="classical", other_targets=["fpv"])
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"others: 0 truths given; .* 1 other targets"):
        env.estimator.update(env.truth, env.camera, env.camera_pose)
    env.close()


def test_episode_figures_count_the_steps_on_another_intruder():
    log = EpisodeLog()
    col = EPISODE_COLUMNS.index
    for k, truth_id in enumerate([1, 1, 2, 2, -1, None, None, 1]):
        row = [0.0] * len(EPISODE_COLUMNS)
        row[col("t")] = k / 30
        row[col("distance")] = 20.0
        row[col("est_has_track")] = 0.0 if truth_id is None else 1.0
        row[col("est_truth_id")] = np.nan if truth_id is None else float(truth_id)
        log.rows.append(tuple(row))
    m = log.metrics((15.0, 40.0), (1920, 1080))
    assert m["other_target_fraction"] == pytest.approx(2 / 6)
    assert m["wrong_track_fraction"] == pytest.approx(3 / 6)


def test_the_command_line_reads_other_targets():
    assert other_targets(["inspire", "mavic:hanging"]) == [{"model": "inspire"},
                                                           {"model": "mavic", "payload": "hanging"}]
    assert other_targets(None) is None
    with pytest.raises(ValueError, match=r"--other-targets\[1\]: 'mavic:' is not allowed"):
        other_targets(["fpv", "mavic:"])
    parser = argparse.ArgumentParser()
    add_env_arguments(parser, scenario=True)
    config, plain = env_options(parser.parse_args(["--other-targets", "fpv:attached", "--perception", "surrogate"]))
    assert config.other_targets[0].payload == "attached"
    assert plain["other_targets"] == [{"model": "fpv", "payload": "attached"}]


def test_flying_into_an_intruder_is_a_collision():
    env = PursuitEnv(other_targets=["inspire"])
    env.reset(seed=0)
    obs_pos = env.truth.observer.position
    env.intruders[0].drone.reset((obs_pos[0] + 0.2, obs_pos[1], obs_pos[2]), 0.0)
    _, _, terminated, _, info = env.step(ZERO)
    assert terminated and info["crash"] == "collision"
    env.close()


def test_each_reset_designates_the_target_anew_and_only_with_intruders():
    env = PursuitEnv(perception="surrogate", other_targets=["mavic"])
    for seed in (0, 1):
        env.reset(seed=seed)
        ref = env.estimator.perception._selector._reference
        assert ref is not None and ref.t == env.truth.t
        assert ref.position == pytest.approx(env.truth.target.position)
    env.close()
    for kwargs in ({}, {"other_targets": ["mavic"], "designate_target": False}):
        env = PursuitEnv(perception="surrogate", **kwargs)
        env.reset(seed=0)
        assert not env.estimator.perception._selector.designated
        env.close()


def test_surrogate_mode_ranges_an_intruder_around_its_own_truth():
    """The error model's draws for an intruder's detections are around that intruder's range (the focal-length
    fallback, which it got before it was modelled, is 0.39 short in log range for this Inspire)."""
    env = PursuitEnv(scenario="chase", perception="surrogate", other_targets=["inspire"])
    env.reset(seed=1000)
    log_ratios = []
    for _ in range(60):
        env.step(ZERO)
        result = env.estimator.last_inputs.result
        for ob in result.observations if result is not None else ():
            if ob.detection.truth_id == OTHER_TARGET_ID0:  # frames are one step old: the range moves < 0.3 m
                log_ratios.append(np.log(ob.rae[0] / ob.range_scale / env.intruder_truths[0].distance))
    assert len(log_ratios) > 20
    assert abs(np.median(log_ratios)) < 0.05
    env.close()


def test_two_intruders_may_not_fly_the_same_curve(tmp_path):
    a = np.array([[0.0, 0.0, 30.0], [50.0, 0.0, 30.0]])
    plan = str(write_flight_plan(tmp_path / "plan.txt", {1: a, 2: a + [0.0, 40.0, 0.0]}))
    with pytest.raises(ConfigError, match=r"other_targets\[1\].flight_plan_curve: 2 is not allowed"):
        EnvConfig.from_dict({"target": {"flight_plan": plan},
                             "other_targets": [{"flight_plan": plan, "flight_plan_curve": 2},
                                               {"flight_plan": plan, "flight_plan_curve": 2}]})
    with pytest.raises(ConfigError, match=r"other_targets\[0\].flight_plan_curve: 1 is not allowed"):
        EnvConfig.from_dict({"target": {"flight_plan": plan}, "other_targets": [{"flight_plan": plan}]})


def test_a_designation_off_by_its_error_leaves_the_sensors_draws_as_they_were():
    exact = PursuitEnv(perception="surrogate", other_targets=["mavic"])
    off = PursuitEnv(perception="surrogate", other_targets=["mavic"], designation_std=(4.0, 1.0))
    errors = []
    try:
        for seed in range(40):
            exact.reset(seed=seed)
            off.reset(seed=seed)
            position, velocity = off.estimator.designation
            ref = off.estimator.perception._selector._reference
            assert ref.position == pytest.approx(position) and ref.velocity == pytest.approx(velocity)
            assert exact.estimator.designation[0] == pytest.approx(exact.truth.target.position)
            errors.append(np.concatenate([position - off.truth.target.position,
                                          velocity - off.truth.target.velocity]))
            # the error comes from a side stream: neither a draw nor a spawn of the env's, so every sensor draw
            # and every stream spawned after it are those without it
            assert off.estimator.rng.bit_generator.state == exact.estimator.rng.bit_generator.state
            assert (off.np_random.bit_generator.seed_seq.n_children_spawned
                    == exact.np_random.bit_generator.seed_seq.n_children_spawned)
        exact.reset()  # without a seed, the next episode does not depend on the designation either
        off.reset()
        assert off.np_random.bit_generator.state == exact.np_random.bit_generator.state
        assert off.truth.target.position == pytest.approx(exact.truth.target.position)
        assert off.intruder_truths[0].target.position == pytest.approx(exact.intruder_truths[0].target.position)
    finally:
        exact.close()
        off.close()
    errors = np.array(errors)
    assert 0.7 * 4.0 < errors[:, :3].std() < 1.3 * 4.0 and 0.7 < errors[:, 3:].std() < 1.3
    assert abs(errors[:, :3].mean()) < 1.5 and abs(errors[:, 3:].mean()) < 0.4  # about 3 σ of a mean of 120
    with pytest.raises(ConfigError, match=r"designation_std: \(4.0, 1.0\) is not allowed without other intruders"):
        PursuitEnv(perception="surrogate", designation_std=(4.0, 1.0))  # the target alone is not designated


def test_a_designation_error_needs_a_designation_and_is_a_flag():
    for options, says in (({"designate_target": False}, "designate_target=False"),
                          ({"perception": "oracle"}, "perception='oracle'")):
        with pytest.raises(ConfigError, match=says) as err:
            EnvConfig.from_dict({"perception": "surrogate", "designation_std": [5, 1], **options})
        assert err.value.field == "designation_std"
    with pytest.raises(ConfigError, match=r"designation_std\[1\]"):
        EnvConfig.from_dict({"perception": "surrogate", "designation_std": [5, -1]})
    parser = argparse.ArgumentParser()
    add_env_arguments(parser, scenario=False)
    config, options = env_options(parser.parse_args(["--perception", "surrogate", "--designation-std", "5", "1"]))
    assert config.designation_std == (5.0, 1.0) and options["designation_std"] == [5.0, 1.0]


def test_an_episodes_figures_say_how_far_off_its_designation_was():
    figures = {}
    for std in ((0.0, 0.0), (6.0, 1.0)):
        env = PursuitEnv(perception="surrogate", other_targets=["mavic"], designation_std=std)
        figures[std] = run_episode(env, PurePursuit(), 1000, 3)
        env.reset(seed=1000)
        drawn = float(np.linalg.norm(env.estimator.designation[0] - env.truth.target.position))
        env.close()
    assert "designation_error_m" not in figures[(0.0, 0.0)]
    assert figures[(6.0, 1.0)]["designation_error_m"] == pytest.approx(drawn) and drawn > 0.0
