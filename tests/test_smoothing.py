"""Post-hoc smoothing of pose tracks (hybridtrack.smoothing): the filters bring a noisy track
towards its truth, angles wrap correctly, bone lengths stay exact, bad input is refused."""

import math

import numpy as np
import pytest

from hybridtrack.body import DOF_INDEX, JOINT_INDEX, N_DOF, BodyDimensions, JointLimits, forward_kinematics
from hybridtrack.errors import InputDataError
from hybridtrack.smoothing import (
    ButterworthConfig,
    FixedLagSmoother,
    KalmanConfig,
    NoFilter,
    OnlineSmoother,
    SmootherConfig,
    SavgolConfig,
    delay_frames,
    distance_weights,
    filter_config,
    filter_from_dict,
    filter_track,
    finite_runs,
    jitter,
    motion_metrics,
    smooth_poses,
    smooth_track,
    velocity_rmse,
)

FPS = 60.0
SEED = 20261215
FILTERS = {
    "butterworth": ButterworthConfig(cutoff_hz=6.0, order=2),
    "kalman": KalmanConfig(),
    "kalman_accel": KalmanConfig(model="acceleration"),
    "savgol": SavgolConfig(window=9, polyorder=2),
}


def _wrap(a):
    return -((-np.asarray(a) + np.pi) % (2 * np.pi) - np.pi)


def truth_track(T=240):
    """A jog-like motion inside the joint limits: forward travel, a slow turn, every joint angle
    a sum of 1-3 Hz sines about the middle of its range."""
    t = np.arange(T) / FPS
    lim = JointLimits()
    lo, hi = lim.lower_array, lim.upper_array
    x = np.zeros((T, N_DOF))
    x[:, 0] = 300.0 * np.sin(0.5 * t)
    x[:, 1] = 2500.0 * t
    x[:, 2] = 950.0 + 30.0 * np.sin(2 * np.pi * 2.8 * t)
    x[:, 5] = 0.6 * t
    rng = np.random.default_rng(SEED)
    for i in range(3, N_DOF):
        if i == 5:
            continue
        a, b = (lo[i], hi[i]) if np.isfinite(lo[i]) else (-1.0, 1.0)
        mid, half = 0.5 * (a + b), 0.3 * (b - a)
        f1, f2, p1, p2 = rng.uniform(0.8, 1.6), rng.uniform(2.0, 3.0), rng.uniform(0, 6.3), rng.uniform(0, 6.3)
        x[:, i] = mid + half * (0.7 * np.sin(2 * np.pi * f1 * t + p1) + 0.3 * np.sin(2 * np.pi * f2 * t + p2))
    return x


def noisy(x, mm=12.0, deg=4.0, seed=SEED):
    rng = np.random.default_rng(seed)
    y = x.copy()
    y[:, :3] += rng.normal(0.0, mm, (len(x), 3))
    y[:, 3:] += rng.normal(0.0, math.radians(deg), (len(x), N_DOF - 3))
    return JointLimits().clamp(y)


def mean_joint_error(a, b):
    return float(np.linalg.norm(a - b, axis=2).mean())


@pytest.mark.parametrize("name", list(FILTERS))
def test_a_noisy_track_is_smoothed_towards_its_truth(name):
    x = truth_track()
    y = noisy(x)
    J_true = forward_kinematics(x).joints
    J_noisy = forward_kinematics(y).joints
    s = smooth_track(y, FILTERS[name], FPS)
    # Measured with these settings (seed above): error 56 -> 21-28 mm, jitter 142 -> 13-26
    # mm/frame^2 (the truth's: 13), velocity RMSE 5900 -> 490-1300 mm/s, delay -0.03 frames.
    # Asserted with room: error at most 0.6 of the noisy track's, jitter 0.25, velocity 0.3.
    assert mean_joint_error(s.joints, J_true) < 0.6 * mean_joint_error(J_noisy, J_true)
    assert jitter(s.joints) < 0.25 * jitter(J_noisy)
    assert velocity_rmse(s.joints, J_true, FPS) < 0.3 * velocity_rmse(J_noisy, J_true, FPS)
    assert abs(delay_frames(s.joints, J_true)) < 0.1
    assert s.unfiltered == ()


def test_a_causal_kalman_filter_smooths_less_and_lags_the_smoother():
    x = truth_track()
    y = noisy(x)
    J_true, J_noisy = forward_kinematics(x).joints, forward_kinematics(y).joints
    causal = smooth_track(y, KalmanConfig(causal=True), FPS).joints
    smooth = smooth_track(y, KalmanConfig(), FPS).joints
    # Measured: error 56 -> 49 mm (causal) and 23.5 (smoothed), jitter 142 -> 51 and 12.5,
    # delay 0.26 and -0.03 frames.
    assert mean_joint_error(causal, J_true) < 0.95 * mean_joint_error(J_noisy, J_true)
    assert jitter(causal) < 0.5 * jitter(J_noisy)
    assert mean_joint_error(smooth, J_true) < 0.6 * mean_joint_error(causal, J_true)
    assert jitter(smooth) < 0.5 * jitter(causal)
    assert delay_frames(causal, J_true) > 0.15 > abs(delay_frames(smooth, J_true))


@pytest.mark.parametrize("name", list(FILTERS))
def test_angles_through_plus_minus_180_degrees_are_filtered_without_a_jump(name):
    x = truth_track(180)
    # The heading turns through +-180 degrees several times; the tracker gives it wrapped.
    x[:, 5] = np.pi - 0.3 + 4.0 * np.sin(np.arange(len(x)) / FPS * 1.3)
    y = noisy(x, deg=2.0)
    y[:, 5] = _wrap(y[:, 5])
    assert np.max(np.abs(np.diff(y[:, 5]))) > 6.0  # the input does jump by a turn
    out = smooth_poses(y, FILTERS[name], FPS)
    step = _wrap(np.diff(out[:, 5]))
    assert np.max(np.abs(step)) < 1.5 * np.max(np.abs(np.diff(x[:, 5])))
    # Close to the truth as a rotation, and within half a turn of the input's own value.
    assert np.max(np.abs(_wrap(out[:, 5] - x[:, 5]))) < math.radians(4.0)
    assert np.max(np.abs(out[:, 5] - y[:, 5])) <= np.pi
    # The joints do not jump either: no frame-to-frame step beyond twice the truth's largest.
    J, G = forward_kinematics(out).joints, forward_kinematics(x).joints
    assert np.max(np.linalg.norm(np.diff(J, axis=0), axis=2)) < 2 * np.max(np.linalg.norm(np.diff(G, axis=0), axis=2))


def test_a_heading_after_a_full_turn_stays_on_its_own_turn():
    x = truth_track(120)
    x[:, 5] = np.linspace(6.5, 7.5, len(x))  # more than a full turn, as the tracker may give it
    out = smooth_poses(noisy(x, deg=1.0), ButterworthConfig(), FPS)
    assert np.all(np.abs(out[:, 5] - x[:, 5]) < 0.1)


BONES = (("r_shoulder", "r_elbow", "r_upper_arm"), ("r_elbow", "r_wrist", "r_lower_arm"),
         ("l_shoulder", "l_elbow", "l_upper_arm"), ("l_elbow", "l_wrist", "l_lower_arm"),
         ("r_hip", "r_knee", "r_upper_leg"), ("r_knee", "r_ankle", "r_lower_leg"),
         ("l_hip", "l_knee", "l_upper_leg"), ("l_knee", "l_ankle", "l_lower_leg"))


@pytest.mark.parametrize("name", list(FILTERS) + ["none"])
def test_bone_lengths_are_unchanged_by_every_filter(name):
    body = BodyDimensions().scaled(0.93)
    y = noisy(truth_track(120), mm=30.0, deg=10.0)
    s = smooth_track(y, FILTERS.get(name, NoFilter()), FPS, body)
    assert np.all(JointLimits().contains(s.poses, tol=1e-12))
    for a, b, part in BONES:
        lengths = np.linalg.norm(s.joints[:, JOINT_INDEX[a]] - s.joints[:, JOINT_INDEX[b]], axis=1)
        np.testing.assert_allclose(lengths, body.length(part), rtol=0, atol=1e-9)


def test_exactness_on_what_each_filter_should_pass_unchanged():
    T = 60
    t = np.arange(T) / FPS
    x = np.zeros((T, N_DOF))
    x[:, 1] = 1000.0 * t
    x[:, 2] = 900.0
    x[:, DOF_INDEX["r_elbow_rx"]] = 0.2 + 0.5 * t
    # Savitzky-Golay keeps a polynomial of its degree; the RTS smoother of a constant-velocity
    # model a ramp; the zero-phase Butterworth (odd extension at the ends) a ramp too, nearly.
    x2 = x.copy()
    x2[:, DOF_INDEX["r_hip_rx"]] = 0.1 + 0.4 * t - 0.5 * t**2
    np.testing.assert_allclose(smooth_poses(x2, SavgolConfig(window=11, polyorder=2), FPS), x2, atol=1e-9)
    np.testing.assert_allclose(smooth_poses(x, KalmanConfig(), FPS), x, atol=1e-5)
    np.testing.assert_allclose(smooth_poses(x, KalmanConfig(model="acceleration"), FPS), x, atol=1e-5)
    # (the filter's initial state is set for a constant: a ramp's first and last frames are off
    # by up to 0.3 mm at 1 m/s)
    bw = smooth_poses(x, ButterworthConfig(), FPS)
    np.testing.assert_allclose(bw[15:-15], x[15:-15], atol=1e-3)
    np.testing.assert_allclose(bw, x, atol=0.5)
    np.testing.assert_array_equal(smooth_poses(x, NoFilter(), FPS), x)


def test_kalman_weights_scale_the_measurement_variance():
    y = noisy(truth_track(90))
    # A weight w divides the measurement variance: w = 4 everywhere is the noise halved (to the
    # start's diffuse prior, which scales with the noise: 1e-8 of a spread).
    a = smooth_poses(y, KalmanConfig(), FPS, weights=np.full(len(y), 4.0))
    b = smooth_poses(y, KalmanConfig(measurement_noise_mm=5.0, measurement_noise_deg=1.5), FPS)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)
    assert np.max(np.abs(a - smooth_poses(y, KalmanConfig(), FPS))) > 1e-2
    # A weight of 0 is no measurement at all: the frame is interpolated from its neighbours.
    w = np.ones(len(y))
    w[40] = 0.0
    y_bad = y.copy()
    y_bad[40, 3:] += 0.5
    np.testing.assert_allclose(smooth_poses(y_bad, KalmanConfig(), FPS, weights=w),
                               smooth_poses(y, KalmanConfig(), FPS, weights=w), atol=1e-12)


def test_weighting_by_distance_discounts_frames_that_fit_badly():
    x = truth_track(150)
    y = noisy(x)
    d = np.full(len(y), 200.0)
    bad = np.arange(30, 150, 15)
    y[bad, 3:] += np.radians(25.0)  # glitches, with a D five times the usual
    d[bad] = 1000.0
    np.testing.assert_allclose(distance_weights(d)[bad], 0.2)
    G = forward_kinematics(x).joints
    plain = smooth_track(y, KalmanConfig(), FPS, distance=d).joints
    weighted = smooth_track(y, KalmanConfig(weight_by_distance=True), FPS, distance=d).joints
    assert mean_joint_error(weighted[bad], G[bad]) < 0.7 * mean_joint_error(plain[bad], G[bad])


def test_short_sequences():
    y = noisy(truth_track(40))
    for cfg in (ButterworthConfig(order=2), ButterworthConfig(order=4), SavgolConfig(window=15, polyorder=3)):
        n = cfg.min_frames()
        assert smooth_poses(y[:n], cfg, FPS).shape == (n, N_DOF)
        with pytest.raises(InputDataError, match=f"needs at least {n} frames, got {n - 1}"):
            smooth_poses(y[: n - 1], cfg, FPS)
    # The Kalman smoother takes any length, one frame included.
    for n in (1, 2, 3):
        out = smooth_poses(y[:n], KalmanConfig(), FPS)
        assert out.shape == (n, N_DOF) and np.all(np.isfinite(out))
    np.testing.assert_allclose(smooth_poses(y[:1], KalmanConfig(), FPS), y[:1])
    # A track's stretch too short for the filter is left as it was, and reported.
    z = y.copy()
    z[5] = np.nan
    s = smooth_track(z, SavgolConfig(window=9), FPS)
    assert s.unfiltered == ((0, 5),)
    np.testing.assert_array_equal(s.poses[:5], z[:5])
    assert np.all(np.isnan(s.poses[5])) and np.all(np.isnan(s.joints[5]))
    np.testing.assert_allclose(s.poses[6:], smooth_poses(z[6:], SavgolConfig(window=9), FPS))
    assert finite_runs(z) == [(0, 5), (6, 40)]


def test_nan_and_bad_input_are_refused_with_clear_errors():
    y = noisy(truth_track(60))
    y[7, 4] = np.nan
    with pytest.raises(InputDataError, match=r"poses: value at index \(7, 4\) is nan"):
        smooth_poses(y, ButterworthConfig(), FPS)
    good = noisy(truth_track(60))
    with pytest.raises(InputDataError, match="Nyquist frequency 30 Hz"):
        smooth_poses(good, ButterworthConfig(cutoff_hz=30.0), FPS)
    with pytest.raises(InputDataError, match="fps"):
        smooth_poses(good, ButterworthConfig(), 0.0)
    with pytest.raises(InputDataError, match="shape"):
        smooth_poses(good[:, :24], ButterworthConfig(), FPS)
    with pytest.raises(InputDataError, match="kalman filter only"):
        smooth_poses(good, SavgolConfig(), FPS, weights=np.ones(60))
    with pytest.raises(InputDataError, match="weights must be >= 0"):
        smooth_poses(good, KalmanConfig(), FPS, weights=-np.ones(60))
    with pytest.raises(InputDataError, match="odd"):
        SavgolConfig(window=10)
    with pytest.raises(InputDataError, match="polyorder must be below"):
        SavgolConfig(window=5, polyorder=5)
    with pytest.raises(InputDataError, match="cutoff_hz"):
        ButterworthConfig(cutoff_hz=-1.0)
    with pytest.raises(InputDataError, match="order"):
        ButterworthConfig(order=0)
    with pytest.raises(InputDataError, match="model"):
        KalmanConfig(model="jerk")
    with pytest.raises(InputDataError, match="measurement_noise_deg"):
        KalmanConfig(measurement_noise_deg=float("nan"))
    with pytest.raises(InputDataError, match="filter must be one of"):
        filter_config("loess")
    with pytest.raises(InputDataError, match=r"not \['window'\]"):
        filter_config("butterworth", window=5)


def test_configs_round_trip_through_their_dict():
    for cfg in [NoFilter(), *FILTERS.values(), KalmanConfig(causal=True, weight_by_distance=True)]:
        assert filter_from_dict(cfg.to_dict()) == cfg
    assert filter_config("savgol", window=7, polyorder=None) == SavgolConfig(window=7)
    assert ButterworthConfig().to_dict() == {"filter": "butterworth", "cutoff_hz": 6.0, "order": 2}


def test_motion_metrics_on_known_motions():
    T = 50
    t = np.arange(T, dtype=float)
    J = np.zeros((T, 2, 3))
    J[:, 0, 0] = 0.5 * 3.0 * t**2  # second difference 3 mm/frame^2
    J[:, 1, 2] = 7.0 * t           # none
    assert jitter(J) == pytest.approx(1.5)
    G = J.copy()
    G[:, 1, 2] = 5.0 * t
    # Velocities differ by 2 mm/frame on one joint of two: RMSE sqrt(2) mm/frame, times fps.
    assert velocity_rmse(J, G, FPS) == pytest.approx(math.sqrt(2.0) * FPS)
    G = forward_kinematics(truth_track(200)).joints
    late = np.empty_like(G)
    late[3:] = G[:-3]
    late[:3] = G[:1]
    assert delay_frames(late, G) == pytest.approx(3.0, abs=0.05)
    # Half a frame late: the mean of two neighbours.
    half = G.copy()
    half[1:] = 0.5 * (G[1:] + G[:-1])
    assert delay_frames(half, G) == pytest.approx(0.5, abs=0.05)
    assert delay_frames(G + 10.0, G) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("lag", [0, 1, 4, 10])
def test_the_fixed_lag_smoother_is_the_fixed_interval_smoother_of_the_frames_so_far(lag):
    x = truth_track(40)
    x[:, 5] = np.pi - 0.2 + 0.02 * np.arange(40)  # the heading crosses +-180 degrees
    y = noisy(x, deg=2.0)
    y[:, 5] = _wrap(y[:, 5])
    cfg = KalmanConfig()
    fl = FixedLagSmoother(cfg, FPS, lag=lag)
    got = [fl.push(p) for p in y]
    assert all(g is None for g in got[:lag])
    for t in range(lag, len(y)):
        # Frame t - lag, from the frames up to t; lag 0: the causal filter.
        want = smooth_poses(y[: t + 1], cfg, FPS)[t - lag] if lag else smooth_poses(y[: t + 1], KalmanConfig(causal=True), FPS)[t]
        np.testing.assert_allclose(got[t], want, rtol=0, atol=1e-7)
    rest = fl.flush()
    assert len(rest) == lag
    if lag:
        np.testing.assert_allclose(np.array(rest), smooth_poses(y, cfg, FPS)[-lag:], rtol=0, atol=1e-7)


def test_the_fixed_lag_smoother_passes_frames_without_an_estimate():
    y = noisy(truth_track(30))
    z = y.copy()
    z[:3] = np.nan           # nobody seen yet
    z[10] = np.nan           # a frame without an estimate, inside the track
    fl = FixedLagSmoother(KalmanConfig(), FPS, lag=2)
    out = [fl.push(p) for p in z]
    out = out[2:] + fl.flush()
    assert len(out) == 30
    assert all(np.all(np.isnan(o)) for o in out[:3])
    assert np.all(np.isfinite(out[10]))
    # Frame 10 is interpolated between its neighbours; a weight of 0 does the same.
    w = np.ones(30)
    w[10] = 0.0
    full = smooth_poses(y[3:], KalmanConfig(), FPS, weights=w[3:])
    fl = FixedLagSmoother(KalmanConfig(), FPS, lag=30)
    for t in range(30):
        fl.push(z[t] if t != 10 else y[t], weight=w[t])
    np.testing.assert_allclose(np.array(fl.flush()[3:]), full, atol=1e-7)
    with pytest.raises(InputDataError, match="pose"):
        fl.push(np.zeros(24))
    with pytest.raises(InputDataError, match="weight"):
        fl.push(np.zeros(25), weight=-1.0)
    with pytest.raises(InputDataError, match="KalmanConfig"):
        FixedLagSmoother(SavgolConfig(), FPS)


def test_the_online_smoother_delays_results_and_restarts_at_a_reinitialisation():
    import dataclasses

    @dataclasses.dataclass
    class Result:  # the fields of the tracker's FrameResult that the smoother reads or writes
        frame: int
        pose: np.ndarray
        joints: np.ndarray
        reinitialised: bool = False
        raw_pose: np.ndarray | None = None

    y = noisy(truth_track(40))
    body = BodyDimensions()
    results = [Result(t, y[t], forward_kinematics(y[t], body).joints, reinitialised=t in (0, 25)) for t in range(40)]
    sm = OnlineSmoother(SmootherConfig(lag=3), FPS, body)
    out, when = [], {}
    for t, r in enumerate(results):
        done = sm.push(r)
        out += done
        when.update({d.frame: t for d in done})
    out += sm.flush()
    assert [r.frame for r in out] == list(range(40))
    # Three frames late; the held frames 22-24 are finished when frame 25 re-initialises.
    assert all(when[f] == f + 3 for f in range(22)) and all(when[f] == 25 for f in (22, 23, 24))
    assert all(when[f] == f + 3 for f in range(25, 37)) and not any(f in when for f in (37, 38, 39))
    cfg = SmootherConfig(lag=3).kalman
    # Two stretches, each smoothed on its own, each frame from the frames up to three later.
    for f in range(40):
        a = 0 if f < 25 else 25
        b = min(f + 4, 25 if f < 25 else 40)
        np.testing.assert_allclose(out[f].pose, smooth_poses(y[a:b], cfg, FPS)[f - a], atol=1e-7)
    np.testing.assert_array_equal(out[7].raw_pose, y[7])
    np.testing.assert_allclose(out[7].joints, forward_kinematics(out[7].pose, body).joints)
    assert SmootherConfig(kalman=cfg.to_dict()) == SmootherConfig()
    with pytest.raises(InputDataError, match="lag"):
        SmootherConfig(lag=-1)
    with pytest.raises(InputDataError, match="causal"):
        SmootherConfig(kalman=KalmanConfig(causal=True))
    with pytest.raises(InputDataError, match="off"):
        OnlineSmoother(SmootherConfig(lag=None), FPS)


def test_filter_track_keeps_the_unfiltered_arrays_and_records_the_filter():
    y = noisy(truth_track(50))
    y[3] = np.nan  # frames 0-2: too short a stretch for a 5-frame window
    body = BodyDimensions()
    track = {"pose": y, "joints": forward_kinematics(np.nan_to_num(y), body).joints, "frames": np.arange(100, 150),
             "distance": np.full(50, 300.0)}
    out, rec = filter_track(track, SavgolConfig(window=5), FPS, body)
    assert rec == {"filter": "savgol", "window": 5, "polyorder": 2, "fps": 60.0, "unfiltered_frames": [[100, 102]]}
    np.testing.assert_array_equal(out["pose_unfiltered"], y)
    np.testing.assert_array_equal(out["frames"], track["frames"])
    np.testing.assert_allclose(out["pose"][4:], smooth_poses(y[4:], SavgolConfig(window=5), FPS))
    same, rec = filter_track(track, NoFilter(), FPS, body)
    assert same["pose"] is y and "pose_unfiltered" not in same and rec["filter"] == "none"


def test_the_cli_filter_options_build_the_configs():
    import argparse

    from hybridtrack._cli.smoothing_args import add_filter_arguments, add_lag_argument, filter_from_args

    p = argparse.ArgumentParser()
    add_filter_arguments(p)
    add_lag_argument(p, 5)
    a = p.parse_args(["--filter", "butterworth", "--cutoff", "4", "--order", "3"])
    assert filter_from_args(a) == ButterworthConfig(cutoff_hz=4.0, order=3) and a.lag == 5
    a = p.parse_args(["--filter", "kalman", "--process-noise-deg", "900", "--lag", "off"])
    assert filter_from_args(a) == KalmanConfig(process_noise_deg=900.0) and a.lag is None
    assert filter_from_args(p.parse_args([])) == NoFilter()
    assert p.parse_args(["--lag", "0"]).lag == 0
    with pytest.raises(InputDataError, match="--window applies to --filter savgol, not --filter butterworth"):
        filter_from_args(p.parse_args(["--filter", "butterworth", "--window", "9"]))
    with pytest.raises(InputDataError, match="odd"):
        filter_from_args(p.parse_args(["--filter", "savgol", "--window", "8"]))


def test_the_causal_preset_has_no_delay():
    c = SmootherConfig.causal()
    assert c.lag == 0 and c.enabled and c.kalman.process_noise_deg > SmootherConfig().kalman.process_noise_deg
    y = noisy(truth_track(5))
    fl = FixedLagSmoother(c.kalman, FPS, lag=0)
    assert all(fl.push(p) is not None for p in y) and fl.flush() == []


def test_motion_metrics_for_the_summary():
    G = forward_kinematics(truth_track(30)).joints
    J = G + np.random.default_rng(1).normal(0.0, 5.0, G.shape)
    m = motion_metrics(J, FPS, G)
    assert m["jitter_mm_per_frame2"] == pytest.approx(jitter(J))
    assert m["truth_jitter_mm_per_frame2"] == pytest.approx(jitter(G))
    assert m["velocity_rmse_mm_per_s"] == pytest.approx(velocity_rmse(J, G, FPS))
    assert m["lag_frames"] == pytest.approx(delay_frames(J, G))
    # Frames without an estimate (NaN) are left out; too short a track gives None, not an error.
    J[:4] = np.nan
    m = motion_metrics(J, FPS, G)
    assert np.isfinite(m["jitter_mm_per_frame2"]) and m["lag_frames"] is None
    assert motion_metrics(J[:2], FPS) == {"jitter_mm_per_frame2": None}
    assert motion_metrics(np.full((5, 15, 3), np.nan), FPS, G[:5])["velocity_rmse_mm_per_s"] is None


def test_the_online_smoother_does_not_smooth_across_dropped_frames():
    import dataclasses

    @dataclasses.dataclass
    class Result:
        frame: int
        pose: np.ndarray
        joints: np.ndarray

    y = noisy(truth_track(20))
    frames = list(range(10)) + list(range(15, 25))  # frames 10-14 dropped (live)
    sm = OnlineSmoother(SmootherConfig(lag=2), FPS)
    out = []
    for f, p in zip(frames, y):
        out += sm.push(Result(f, p, np.zeros((15, 3))))
    out += sm.flush()
    assert [r.frame for r in out] == frames
    cfg = SmootherConfig().kalman
    np.testing.assert_allclose(out[12].pose, smooth_poses(y[10:15], cfg, FPS)[2], atol=1e-7)
    np.testing.assert_allclose(out[9].pose, smooth_poses(y[:10], cfg, FPS)[9], atol=1e-7)
