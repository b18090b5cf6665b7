"""The catching episode (paper III-D): target selection, the success rule, the task in the loop."""

from __future__ import annotations

import numpy as np
import pytest
from stand_ins import Ballistic, closest_scorer

from warpcatch.system.targets import DT, TargetSelector
from warpcatch.tasks.catch import FAILURES, failure_reason, hold_condition


def history(n, x0, vx, t_now):
    """``window + 2`` samples of objects flying along -x at ``vx`` through x0 at t_now."""
    k = Ballistic.window + 2
    ts = t_now + (np.arange(k) - (k - 1)) * DT
    pos = np.zeros((n, k, 3))
    pos[:, :, 0] = x0 + vx * (ts - t_now)
    pos[:, :, 2] = 1.0
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, k, 1))
    return pos, quat, np.full(n, t_now)


def test_selector_picks_the_best_pose_in_the_region_and_its_arrival_time():
    pred = Ballistic()
    sel = TargetSelector(pred, closest_scorer, 2, horizon=40, x_range=(0.25, 0.7))
    pos, quat, t = history(2, 2.0, -5.0, 0.2)
    hand = np.array([[0.5, 0.0, 1.0], [0.0, 0.0, 1.0]])
    have = sel.update(pos, quat, t, hand, np.tile([1.0, 0, 0, 0], (2, 1)))
    assert have.all()
    # world 0: the pose at x = 0.5 (0.3 s ahead); world 1: its hand at x = 0 lies outside the
    # region, so the closest pose inside it, x = 0.25 (0.35 s ahead)
    np.testing.assert_allclose(sel.target_pos[:, 0], [0.5, 0.25], atol=1e-9)
    np.testing.assert_allclose(sel.arrival, [0.30, 0.35], atol=1e-9)


def test_selector_reuses_its_prediction_until_due_or_off_course():
    pred = Ballistic()
    sel = TargetSelector(pred, closest_scorer, 1, horizon=60, predict_every=3, repredict_distance=0.02)
    hand, hq = np.array([[0.5, 0.0, 1.0]]), np.array([[1.0, 0, 0, 0]])
    sel.update(*history(1, 2.0, -5.0, 0.20), hand, hq)
    assert pred.calls == 1
    sel.update(*history(1, 1.9, -5.0, 0.22), hand, hq)  # on course: the cached trajectory serves
    assert pred.calls == 1 and sel.arrival[0] == pytest.approx(0.28)
    sel.update(*history(1, 1.8, -5.0, 0.24), hand, hq)
    assert pred.calls == 1
    sel.update(*history(1, 1.7, -5.0, 0.26), hand, hq)  # due (3 updates since the prediction)
    assert pred.calls == 2
    sel.update(*history(1, 1.5, -5.0, 0.28), hand, hq)  # 10 cm off the prediction: predicted again
    assert pred.calls == 3 and sel.stats["repredict_deviation"] == 1
    sel.reset(np.array([True]))
    assert not sel.have[0] and np.isinf(sel.arrival[0])


# the Panda + Allegro spec's key-point sides: 4 palm, 9 finger (index, middle, ring), 3 thumb
PANDA_SIDES = np.array([0] * 4 + [1] * 9 + [2] * 3)


def _held(*a, **kw):
    return hold_condition(*a, kp_side=kw.pop("kp_side", PANDA_SIDES), **kw)


def test_the_shipped_spec_gives_every_key_point_its_side():
    from warpcatch.assets.scene import build_scene

    assert build_scene(("ball",), object_contacts=False).kp_side.tolist() == PANDA_SIDES.tolist()


def test_the_sides_come_from_the_spec_not_from_the_key_points_order():
    """A hand of 5 key-points, thumb first: touching key-points 0 and 4 is thumb and palm."""
    kc, obj, centre, v_obj, v_palm = np.zeros((1, 5), int), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), \
        np.zeros((1, 3))
    kc[0, [0, 4]] = 1
    held, sides = hold_condition(kc, obj, centre, v_obj, v_palm, [False], 0.1, 0.3, kp_side=[2, 1, 1, 1, 0])
    assert held[0] and sides[0] == 2
    held, sides = hold_condition(kc, obj, centre, v_obj, v_palm, [False], 0.1, 0.3, kp_side=[2, 1, 1, 1, 2])
    assert not held[0] and sides[0] == 1


def _hand(n=1):
    return np.zeros((n, 16), int), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))


def test_an_object_resting_in_the_closed_hand_is_held():
    kc, obj, centre, v_obj, v_palm = _hand()
    kc[0, 1] = kc[0, 5] = 1  # palm and index finger
    obj[0] = [0.02, 0.0, 0.0]
    held, sides = _held(kc, obj, centre, v_obj, v_palm, [False], 0.1, 0.3)
    assert held[0] and sides[0] == 2
    # moving with the hand counts as held, too
    held, _ = _held(kc, obj, centre, v_obj + 1.0, v_palm + 1.0, [False], 0.1, 0.3)
    assert held[0]


def test_a_long_object_held_off_its_middle_is_held_by_its_axis_not_by_its_centre():
    """CatchConfig.hold_reference "axis": the grasp centre within grasp_radius of the object's
    major axis between the ends of its geometry; "centre" (the rule before): of its centre."""
    kc, obj, centre, v_obj, v_palm = _hand(3)
    kc[:, 1] = kc[:, 5] = 1  # palm and index finger
    obj[:] = [[0.0, 0.0, 0.13], [0.0, 0.0, 0.13], [0.0, 0.0, 0.25]]  # 13 cm, 13 cm, 25 cm along z
    axis = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # a cylinder, a ball, a cylinder
    span = np.array([[-0.1, 0.1], [0.0, 0.0], [-0.1, 0.1]])  # 200 mm long
    by_centre, _ = _held(kc, obj, centre, v_obj, v_palm, [False] * 3, 0.1, 0.3)
    by_axis, _ = _held(kc, obj, centre, v_obj, v_palm, [False] * 3, 0.1, 0.3, obj_axis=axis, axis_span=span)
    assert not by_centre.any()
    # the first cylinder's end is 3 cm from the grasp centre; the ball has no axis; the second
    # cylinder's end is 15 cm away
    assert by_axis.tolist() == [True, False, False]


def test_distance_to_axis_segment_against_a_dense_segment():
    from warpcatch.tasks.catch import distance_to_axis_segment

    rng = np.random.default_rng(3)
    n = 200
    p, c = rng.normal(0, 0.2, (n, 3)), rng.normal(0, 0.2, (n, 3))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u[:20] = 0.0  # objects without an axis: the centre
    lo = rng.uniform(-0.15, 0.0, n)
    span = np.stack([lo, lo + rng.uniform(0.0, 0.3, n)], 1)
    s = np.linspace(0.0, 1.0, 20001)
    pts = c[:, None] + (span[:, :1] + s[None] * (span[:, 1:] - span[:, :1]))[..., None] * u[:, None]
    want = np.linalg.norm(pts - p[:, None], axis=2).min(1)
    np.testing.assert_allclose(distance_to_axis_segment(p, c, u, span), want, atol=1e-5)


def test_axis_spans_of_the_catalog():
    from warpcatch.assets.objects import load_catalog

    cat = load_catalog()
    spans = cat.axis_spans(["cylinder0", "ball", "chips_can"])
    np.testing.assert_allclose(spans, [[-0.1, 0.1], [0.0, 0.0], [-0.125, 0.125]], atol=1e-6)  # catalog sizes


def test_dropped_and_bounced_objects_are_not_held_and_fail():
    kc, obj, centre, v_obj, v_palm = _hand()
    kc[0, 1] = kc[0, 14] = 1  # palm and thumb
    assert not _held(kc, obj, centre, v_obj, v_palm, [True], 0.1, 0.3)[0][0]  # on the floor
    v_obj[0] = [2.0, 0.0, 0.0]  # bouncing off: fast relative to the palm
    assert not _held(kc, obj, centre, v_obj, v_palm, [False], 0.1, 0.3)[0][0]
    kc[:] = 0
    kc[0, 2] = 1  # one side only
    assert not _held(kc, obj, centre, np.zeros((1, 3)), v_palm, [False], 0.1, 0.3)[0][0]
    f = lambda **kw: FAILURES[int(failure_reason(*(np.array([kw.get(k, False)]) for k in (  # noqa: E731
        "success", "floor", "before", "held_end", "two_sided", "after")))[0])]
    assert f(success=True) == "none"
    assert f(floor=True, two_sided=True) == "floor"
    assert f(before=True, after=True) == "collision"
    assert f(two_sided=True, after=True) == "slip"
    assert f(after=True) == "imbalance"
    assert f() == "never_reached"
    assert f(held_end=True, two_sided=True, after=True) == "timeout"


@pytest.fixture(scope="module")
def catch_task():
    from warpcatch.tasks.registry import make_task

    task = make_task("catch", 8, seed=2, after_switch="scripted", predict_every=5)
    yield task
    task.close()


def test_catch_episode_in_the_loop(catch_task):
    """A whole episode with the shipped modules: reward only after the switch, the switch sticks,
    targets appear once the predictor has its window, every episode ends at the time limit with
    a success flag and one of the failure reasons."""
    t = catch_task
    obs = t.reset(seed=2)
    assert obs.shape == (8, t.obs_dim) and (obs[:, -1] == 0).all()
    switched = np.zeros(8, bool)
    had_target = np.zeros(8, bool)
    for step in range(t.max_episode_steps):
        r = t.step(np.zeros((8, t.act_dim), np.float32))
        if step < t.max_episode_steps - 1:
            assert not r.done.any()
            now = r.info["phase"] == 1
            assert (now | ~switched).all()  # once switched, always switched
            switched = now
            assert (r.reward[~now] == 0).all()
            had_target |= np.isfinite(r.info["arrival"])
    assert r.truncated.all()
    assert had_target.any() and switched.any()
    assert set(r.info["failure"].tolist()) <= set(range(len(FAILURES)))
    assert ((r.info["failure"] == 0) == r.success).all()


def test_every_member_of_the_training_family_is_thrown_and_simulated():
    """The generated family (issue 30, ours) in one batch: each world throws its own member (16
    variants in one model: boxes, cylinders, capsules, ellipsoids, convex meshes), the scripted
    catch runs to the time limit with finite observations, and the failure reasons are the task's."""
    from warpcatch.assets.objects import load_catalog
    from warpcatch.tasks.registry import make_task

    family = tuple(load_catalog(user=False).names("family"))
    n = len(family)
    task = make_task("catch", n, seed=5, objects=family, after_switch="scripted", predict_every=5)
    try:
        task.world_objects = np.arange(n)
        obs = task.reset(seed=5)
        assert task.sim.variant.numpy().tolist() == list(range(n))
        for _ in range(task.max_episode_steps):
            r = task.step(np.zeros((n, task.act_dim), np.float32))
            assert np.isfinite(r.obs).all()
        assert r.truncated.all() and obs.shape == (n, task.obs_dim)
        assert set(r.info["failure"].tolist()) <= set(range(len(FAILURES)))
        assert ((r.info["failure"] == 0) == r.success).all()
        # the reaching policy brings the hand to most of them (the hand touched the object)
        assert (r.info["failure"] != FAILURES.index("never_reached")).sum() >= n // 2
    finally:
        task.close()


def test_soft_catch_prior_moves_to_the_object_and_closes_near_it():
    from warpcatch.tasks.catch import soft_catch_prior

    open_a, closed_a = -np.ones(16) * 0.5, np.ones(16) * 0.4
    p_rel = np.array([[0.3, 0.0, 0.0], [0.05, 0.0, 0.0]])
    v = np.array([[-4.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    a = soft_catch_prior(p_rel, v, 0.12, 2.0, 0.35, 1.7, open_a, closed_a)
    assert a.shape == (2, 22) and (np.abs(a) <= 1).all()
    np.testing.assert_allclose(a[0, :3], [(2.0 * 0.3 - 0.35 * 4.0) / 1.7, 0.0, 0.0])  # follows the object
    np.testing.assert_allclose(a[1, :3], [2.0 * 0.05 / 1.7, 0.0, 0.0])  # towards it
    assert (a[:, 3:6] == 0).all()
    np.testing.assert_allclose(a[0, 6:], open_a)  # far: open
    np.testing.assert_allclose(a[1, 6:], closed_a)  # within 12 cm: closed


@pytest.mark.parametrize("name,noise", [("catch", (0.005, 5.0)), ("gate", (0.0, 0.0))])
def test_tasks_with_the_stream_predictor_read_each_sample_once(name, noise):
    """CatchConfig(predictor_checkpoint=<the stream model>, predict_every=1) in the catching task
    (noisy, filtered samples through the NoisyObserver) and the gate task (exact samples): every
    update the worlds' streams read exactly the samples that are new, the newest state the one
    the window mode would build from the samples the task gave; ~6 s each."""
    import torch

    from warpcatch.paths import shipped_checkpoint
    from warpcatch.states import finite_difference_states
    from warpcatch.tasks.registry import make_task

    torch.set_num_threads(1)
    n = 2
    task = make_task(name, n, seed=1, predictor_checkpoint=str(shipped_checkpoint("predictor_stream")),
                     predict_every=1, obs_noise=noise)
    try:
        sel = task.selector
        assert sel.mode == "stream" and task.cfg.predict_every == 1 and (task.observer is not None) == any(noise)
        task.reset(seed=1)
        k, window = sel.samples_needed, task.predictor.window
        updates = np.zeros(n, int)
        for _ in range(14):
            hs = task.object_samples(k)
            before = sel.stream.count.numpy().copy()
            live = hs["valid"].all(axis=1) & ((task.phase == 0) | (name == "gate"))
            task.step(np.zeros((n, task.act_dim), np.float32))
            count = sel.stream.count.numpy()
            assert (count[~live] == before[~live]).all()
            new = np.where(updates == 0, window, 2)  # the first update reads the window, then 2 a step
            assert (count[live] == before[live] + new[live]).all()
            np.testing.assert_allclose(sel.observed_time[live], hs["time"][live, -1])
            if live.any():
                last = finite_difference_states(hs["pos"][live], hs["quat"][live])[:, -1]
                np.testing.assert_allclose(sel.stream.last.numpy()[live], last, atol=1e-5)
            updates += live
        assert updates.min() >= 5 and sel.stats["stream_restarts"] == 0
        assert sel.stats["observed_states"] == int(sel.stream.count.sum()) and sel.have.any()
    finally:
        task.close()


def _fly_through_observer(ob, n, steps=40, seed=0):
    """Push an exact drag-free flight into ``ob``; returns the true position and velocity at the end."""
    g = np.array([0.0, 0.0, -9.81])
    v0, p0 = np.array([-4.5, 0.0, 3.0]), np.array([2.75, -0.5, 0.8])
    ob.reset(np.ones(n, bool))
    for i in range(steps):
        t = i * 0.01
        ob.push(np.tile(p0 + v0 * t + 0.5 * g * t * t, (n, 1)), np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                np.full(n, t), np.ones(n, bool))
    return p0 + v0 * t + 0.5 * g * t * t, v0 + g * t


def test_observer_fit_removes_the_filter_lag_and_averages_the_noise():
    from warpcatch.system.observer import NoisyObserver, lowpass_delay, polynomial_fit_matrix

    # the biquad's DC delay against a numerically filtered ramp
    ob = NoisyObserver(1, 0.0, 0.0)
    b0, b1, b2, a1, a2 = ob.filter.coeffs
    x, y = np.arange(400.0), np.zeros(400)
    for k in range(2, 400):
        y[k] = b0 * x[k] + b1 * x[k - 1] + b2 * x[k - 2] - a1 * y[k - 1] - a2 * y[k - 2]
    assert x[-1] - y[-1] == pytest.approx(lowpass_delay(ob.filter.coeffs), abs=1e-6)
    # a least-squares quadratic fit recovers a parabola exactly
    t = (np.arange(7) - 6) * 0.01
    np.testing.assert_allclose(polynomial_fit_matrix(7, 0.0, 2) @ (1.0 + 2.0 * t + 3.0 * t * t), [1.0, 2.0, 3.0],
                               atol=1e-9)
    np.testing.assert_allclose(polynomial_fit_matrix(7, 0.0, 1) @ (1.0 + 2.0 * t), [1.0, 2.0], atol=1e-9)
    # noise-free: the filtered pose lags a flight by centimetres; both fits take the lag out
    true_p, true_v = _fly_through_observer(ob, 1)
    assert np.linalg.norm(ob.latest()["pos"][0] - true_p) > 0.03
    for accel in (None, (0.0, 0.0, -9.81)):
        fit = NoisyObserver(1, 0.0, 0.0, fit_window=30, fit_acceleration=accel)
        _fly_through_observer(fit, 1)
        np.testing.assert_allclose(fit.latest()["pos"][0], true_p, atol=1e-5)
        np.testing.assert_allclose(fit.latest()["linvel"][0], true_v, atol=1e-3)
        np.testing.assert_allclose(fit.samples(12)["pos"][0, -1], true_p, atol=1e-5)
    # 5 cm noise: the ballistic fit's velocity error is several times smaller than the backward difference's
    n = 128
    errs = {}
    for w in (0, 30):
        o = NoisyObserver(n, 0.05, 0.0, seed=3, fit_window=w, fit_acceleration=(0.0, 0.0, -9.81) if w else None)
        _, true_v = _fly_through_observer(o, n)
        errs[w] = np.sqrt(np.mean(np.sum((o.latest()["linvel"] - true_v) ** 2, axis=1)))
    assert errs[30] < 0.2 * errs[0], errs


def test_lowpass_noise_gain_is_the_rms_of_the_impulse_response():
    from scipy.signal import lfilter

    from warpcatch.system.observer import NoisyObserver, lowpass_noise_gain

    b0, b1, b2, a1, a2 = NoisyObserver(1, 0.0, 0.0).filter.coeffs
    impulse = np.zeros(400)
    impulse[0] = 1.0
    h = lfilter([b0, b1, b2], [1.0, a1, a2], impulse)
    assert lowpass_noise_gain((b0, b1, b2, a1, a2)) == pytest.approx(np.sqrt(np.sum(h * h)), rel=1e-9)
    # and it is the filtered white noise's rms
    x = np.random.default_rng(0).normal(size=200_000)
    assert np.std(lfilter([b0, b1, b2], [1.0, a1, a2], x)) == pytest.approx(lowpass_noise_gain((b0, b1, b2, a1, a2)),
                                                                           rel=0.02)


def test_observer_break_follows_an_object_stopped_in_flight():
    """A flight that stops dead (caught) at 0.3 s: the ballistic fit alone still reports the
    flight's velocity 0.1 s later; with ``break_window`` the world's flight ends within a few
    samples and the constant-velocity fit reports the object at rest. With 5 cm noise no
    uninterrupted flight of 128 counts as ended."""
    from warpcatch.system.observer import NoisyObserver

    g = np.array([0.0, 0.0, -9.81])
    v0, p0 = np.array([-4.5, 0.0, 3.0]), np.array([2.75, -0.5, 0.8])

    def fly(ob, n, stop_at=None, steps=40):
        ob.reset(np.ones(n, bool))
        ended = None
        for i in range(steps):
            t = i * 0.01 if stop_at is None else min(i * 0.01, stop_at)
            ob.push(np.tile(p0 + v0 * t + 0.5 * g * t * t, (n, 1)), np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                    np.full(n, i * 0.01), np.ones(n, bool))
            ob.latest()
            if ended is None and ob.broken.any():
                ended = i
        return ended

    plain = NoisyObserver(1, 0.0, 0.0, fit_window=30, fit_acceleration=g)
    fly(plain, 1, stop_at=0.3)
    assert np.linalg.norm(plain.latest()["linvel"][0]) > 3.0  # still the flight's
    brk = NoisyObserver(1, 0.0, 0.0, fit_window=30, fit_acceleration=g, break_window=10)
    ended = fly(brk, 1, stop_at=0.3, steps=50)  # the filter settles within ~10 samples of the stop
    assert ended is not None and 30 <= ended <= 33
    np.testing.assert_allclose(brk.latest()["linvel"][0], 0.0, atol=2e-3)
    stop = p0 + v0 * 0.3 + 0.5 * g * 0.09
    np.testing.assert_allclose(brk.latest()["pos"][0], stop, atol=1e-4)
    # noise: an uninterrupted flight is not taken for a stop
    noisy = NoisyObserver(128, 0.05, 0.0, seed=3, fit_window=30, fit_acceleration=g, break_window=10)
    assert fly(noisy, 128) is None
    # after a reset a world flies again
    noisy.reset(np.ones(128, bool))
    assert not noisy.broken.any()


def test_observer_hand_model_follows_an_object_carried_by_the_hand():
    """A flight caught at 0.3 s by a hand moving at 1.2 m/s that then carries the object 4 cm
    off its grasp centre: with ``hold_window`` and ``break_near`` the flight ends where the fit
    comes within 0.12 m of the grasp centre, the position is the grasp centre plus the mean
    offset (against plain numpy over the same filtered samples) and the velocity the hand's;
    the constant-velocity fit, at 15 cm noise, is several times further off. A flight that
    passes 0.5 m from the hand never ends."""
    from warpcatch.errors import WarpcatchError
    from warpcatch.system.observer import NoisyObserver

    g = np.array([0.0, 0.0, -9.81])
    v0, p0 = np.array([-4.5, 0.0, 3.0]), np.array([2.75, -0.5, 0.8])
    vh, off = np.array([-1.2, 0.0, 0.3]), np.array([0.0, 0.03, -0.0265])
    tc = 0.3
    pc = p0 + v0 * tc + 0.5 * g * tc * tc  # where it is caught

    def hand(t):
        return pc - off + vh * (t - tc)

    def obj(t):
        return p0 + v0 * t + 0.5 * g * t * t if t < tc else pc + vh * (t - tc)

    def fly(ob, n, steps=45, miss=0.0):
        ob.reset(np.ones(n, bool))
        for i in range(steps):
            t = i * 0.01
            ob.push(np.tile(obj(t), (n, 1)), np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.full(n, t),
                    np.ones(n, bool), ref=np.tile(hand(t) + [0.0, miss, 0.0], (n, 1)))
            ob.latest()
        return t

    kw = dict(fit_window=30, fit_acceleration=g, break_window=10)
    exact = NoisyObserver(1, 0.0, 0.0, hold_window=10, break_near=0.12, **kw)
    t = fly(exact, 1)
    assert exact.broken[0]
    # the fit reached 0.12 m of the grasp centre (lagging the object by the filter's settling) near 0.28 s
    assert 25 <= exact.break_count[0] <= 31, exact.break_count
    np.testing.assert_allclose(exact.latest()["linvel"][0], vh, atol=1e-6)  # the hand's velocity
    np.testing.assert_allclose(exact.latest()["pos"][0], obj(t), atol=2e-3)
    # the offset against plain numpy: the mean of filtered position less the lagged reference
    s = exact._raw(11)
    lagged = s["ref"][0, 1:] - exact.delay * (s["ref"][0, 1:] - s["ref"][0, :-1])
    np.testing.assert_allclose(exact.hold_offsets()[1][0], np.mean(s["pos"][0, 1:] - lagged, axis=0), atol=1e-12)
    np.testing.assert_allclose(exact.samples(4)["pos"][0], s["ref"][0, -4:] + exact.hold_offsets()[1][0], atol=1e-12)
    # four samples after the break: the mean over those four only
    b = int(exact.break_count[0])
    short = NoisyObserver(1, 0.0, 0.0, hold_window=10, break_near=0.12, **kw)
    fly(short, 1, steps=b + 4)
    assert short.break_count[0] == b
    s4 = short._raw(5)
    lag4 = s4["ref"][0, 1:] - short.delay * (s4["ref"][0, 1:] - s4["ref"][0, :-1])
    np.testing.assert_allclose(short.hold_offsets()[1][0], np.mean(s4["pos"][0, 1:] - lag4, axis=0), atol=1e-12)
    with pytest.raises(WarpcatchError, match="needs ref"):  # the hand model without the grasp centre
        short.push(np.zeros((1, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (1, 1)), np.zeros(1), np.ones(1, bool))
    # a flight that passes far from the hand never ends
    far = NoisyObserver(1, 0.0, 0.0, hold_window=10, break_near=0.12, **kw)
    fly(far, 1, steps=29, miss=0.5)
    assert not far.broken[0]
    # 15 cm noise: the hand model's error against the constant-velocity fit's, 128 worlds
    errs = {}
    for h in (0, 10):
        ob = NoisyObserver(128, 0.15, 0.0, seed=5, hold_window=h, break_near=0.12 if h else 0.0, **kw)
        t = fly(ob, 128, steps=50)
        est = ob.latest()
        errs[h] = (np.sqrt(np.mean(np.sum((est["pos"] - obj(t)) ** 2, axis=1))),
                   np.sqrt(np.mean(np.sum((est["linvel"] - vh) ** 2, axis=1))))
    assert errs[10][0] < 0.5 * errs[0][0] and errs[10][1] < 0.2 * errs[0][1], errs


def test_push_recent_hands_each_sample_its_interpolated_reference():
    """NoisyObserver.push_recent (the task's and the controller's way in) against plain pushes
    with the reference interpolated here as the catching task did it before the two shared it:
    at a reset, the grasp centre then is every sample's reference; later, each new sample's
    is interpolated in time between the grasp centre at the last call and now. Three worlds,
    0-3 new samples a call, two partial resets, the hand model taking over; equal to the bit."""
    from warpcatch.errors import WarpcatchError
    from warpcatch.system.observer import NoisyObserver

    n = 3
    kw = dict(fit_window=30, fit_acceleration=(0.0, 0.0, -9.81), break_window=10, hold_window=10, break_near=0.12)
    a, b = NoisyObserver(n, 0.05, 0.0, seed=1, **kw), NoisyObserver(n, 0.05, 0.0, seed=1, **kw)
    rng = np.random.default_rng(0)
    clock = np.zeros(n)
    prev, prev_t, fresh_reset = np.zeros((n, 3)), np.full(n, -1.0), np.ones(n, bool)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 3, 1))
    hand = lambda t: np.stack([1.0 - 2.0 * t, -0.5 + 0.1 * t, 0.8 + 0.2 * t], -1)  # noqa: E731
    for step in range(60):
        if step in (20, 41):
            m = np.array([True, False, step == 41])
            a.reset(m)
            b.reset(m)
            fresh_reset |= m
            clock[m] = 0.0
        new = rng.integers(0, 4, n)
        times = clock[:, None] + 0.01 * (np.arange(3)[None, :] - 2 + new[:, None])  # the newest last
        clock += 0.01 * new
        pos = hand(times) + [0.05, 0.0, 0.0]  # moving with the hand, within break_near of it
        g = hand(times[:, -1])
        a.push_recent(pos, quat, times, new, ref=g)
        # the reference as the task had it: at the reset the grasp centre then, later interpolated
        first = fresh_reset & (new > 0)
        prev[first], prev_t[first] = g[first], -1.0
        fresh_reset &= ~first
        alpha = np.clip((times - prev_t[:, None]) / np.maximum(times[:, -1:] - prev_t[:, None], 1e-9), 0.0, 1.0)
        refs = prev[:, None] + alpha[:, :, None] * (g - prev)[:, None]
        for j in range(3):
            b.push(pos[:, j], quat[:, j], times[:, j], new >= 3 - j, ref=refs[:, j])
        took = new > 0
        prev[took], prev_t[took] = g[took], times[took, -1]
        for key in ("pos", "quat", "time", "valid", "ref"):
            np.testing.assert_array_equal(a.samples(12)[key], b.samples(12)[key], err_msg=f"step {step} {key}")
        for key in ("pos", "linvel"):
            np.testing.assert_array_equal(a.latest()[key], b.latest()[key], err_msg=f"step {step} {key}")
    assert a.broken.all()  # the hand model took over in every world, after the resets too
    with pytest.raises(WarpcatchError, match="needs ref"):
        a.push_recent(pos, quat, times, new)


def test_noise_levels_draw_each_episode_s_noise_and_level_zero_is_exact():
    """CatchConfig.obs_noise_levels (training): each world's episode gets obs_noise times one of
    the levels; a level-0 world's modules see the simulator's exact poses, the others the
    noisy estimate (here with Table I's noise-15 estimator settings); the filter's sigma and the
    break distance follow each world's level; ~5 s."""
    from warpcatch.system.observer import lowpass_noise_gain
    from warpcatch.tasks.registry import make_task

    n = 6
    task = make_task("catch", n, seed=4, obs_noise=(0.15, 15.0), obs_fit=30, obs_break=10, obs_hold=10,
                     obs_near=0.12, obs_noise_levels=(0.0, 1.0), predict_every=5)
    try:
        task.reset(seed=4)
        lv = task.noise_level.copy()
        assert set(lv.tolist()) == {0.0, 1.0}, lv
        want = lv[:, None] * [0.15, np.deg2rad(15.0)]
        np.testing.assert_allclose(task.observer.sigma, want)
        np.testing.assert_allclose(task.observer.filter.sigma.numpy(), want, rtol=1e-6)  # what the kernel reads
        gain = lowpass_noise_gain(task.observer.filter.coeffs)
        np.testing.assert_allclose(task.observer.break_distance, np.maximum(0.005, 3.0 * want[:, 0] * gain))
        for _ in range(12):
            task.step(np.zeros((n, task.act_dim), np.float32))
        st, v = task.object_state(), task.sim.views
        ex = lv == 0.0
        np.testing.assert_array_equal(st["pos"][ex], v["obj_pos"][ex])
        np.testing.assert_array_equal(st["linvel"][ex], v["obj_linvel"][ex])
        np.testing.assert_array_equal(task.object_samples(4)["pos"][ex], task.sim.estimator_samples(4)["pos"][ex])
        assert (np.linalg.norm(st["pos"][~ex] - v["obj_pos"][~ex], axis=1) > 1e-3).all()
        # a later reset draws again, from the task's generator
        draws = [lv]
        for sd in (5, 6, 7):
            task.reset(seed=sd)
            draws.append(task.noise_level.copy())
        assert any((d != lv).any() for d in draws[1:])
    finally:
        task.close()


def test_gate_weight_is_the_paper_blend_or_a_residual_on_the_switch():
    from warpcatch.tasks.gate import gate_weight

    a = np.array([-1.0, -0.4, 0.0, 0.3, 1.0, -0.2, 0.5])
    s = np.array([0, 0, 0, 0, 0, 1, 1])
    np.testing.assert_allclose(gate_weight(a, s), (a + 1.0) / 2.0)  # paper III-E: s is ignored
    np.testing.assert_allclose(gate_weight(a, s, "switch"), np.clip(s + a, 0.0, 1.0))
    np.testing.assert_array_equal(gate_weight(np.zeros(7), s, "switch"), s)  # a zero action is the switch
    from warpcatch.errors import WarpcatchError

    with pytest.raises(WarpcatchError, match="gate prior"):
        gate_weight(a, s, "soft")


def test_gate_with_the_switch_prior_and_a_zero_action_is_the_hand_coded_switch():
    """GateTask(gate_prior="switch") with a zero gating action against the catching task's
    hard switch (T = gate_prior_time = 0.15 s), same seed: the same switch steps, the same hand
    until the switch, w_g 0 then 1; the flag observed is s of the step before; ~10 s."""
    import torch

    from warpcatch.tasks.registry import make_task

    torch.set_num_threads(1)
    n, steps = 4, 40
    gate = make_task("gate", n, seed=3, gate_prior="switch", catch_x=(0.0, 0.7), approach="velocity")
    catch = make_task("catch", n, seed=3, switch_time=(0.15, 0.15), after_switch="none", catch_x=(0.0, 0.7),
                      approach="velocity")
    try:
        assert gate.obs_dim == 59  # S_r U S_g and the flag
        og, _ = gate.reset(seed=3), catch.reset(seed=3)
        before = np.zeros(n, bool)
        for _ in range(steps):
            np.testing.assert_array_equal(og[:, -1], before.astype(np.float32))
            rg = gate.step(np.zeros((n, 1), np.float32))
            rc = catch.step(np.zeros((n, 22), np.float32))
            np.testing.assert_array_equal(rg.info["switch_step"], rc.info["switch_step"])
            assert rg.acted is None and not rc.acted.any()  # the gate acts always; the baseline's agent never
            np.testing.assert_array_equal(rg.info["w_g"], (rc.info["switch_step"] >= 0).astype(float))
            pre = rc.info["switch_step"] < 0  # not switched yet: both run the reaching policy alone
            np.testing.assert_allclose(gate.sim.views["palm_pos"][pre], catch.sim.views["palm_pos"][pre], atol=1e-6)
            before = gate.prior_on.copy()
            og = rg.obs
        assert (rc.info["switch_step"] >= 0).sum() >= 2  # the switch happened in most worlds
    finally:
        gate.close()
        catch.close()


def test_the_vecenv_says_which_worlds_executed_the_agents_action():
    """``TaskVecEnv.last_acted`` is the catching task's switch: False while the reaching policy
    moves the hand, True from the step the agent's action is executed (the observed phase flag
    says so one step later); what ``PPOConfig.mask_unused_actions`` reads."""
    import warpcatch

    n = 4
    v = warpcatch.make_vec_env("catch", n, seed=3, switch_time=(0.15, 0.15), catch_x=(0.0, 0.7), approach="velocity")
    try:
        v.reset()
        seen = np.zeros(n, bool)
        for _ in range(40):
            obs, _, dones, _ = v.step(np.zeros((n, 22), np.float32))
            acted = v.last_acted
            assert acted.shape == (n,) and acted.dtype == bool
            np.testing.assert_array_equal(acted[~dones], obs[~dones, -1] == 1.0)
            assert (acted | ~seen).all()  # the switch sticks
            seen |= acted
        assert seen.sum() >= 2
    finally:
        v.close()


def test_action_rate_penalty_charges_the_change_of_the_executed_arm_action():
    """CatchConfig.action_rate_penalty (ours): after the switch, minus the penalty times the
    norm of the change of the executed arm action from the step before (no prior here, so the
    agent's own); none at the switch step itself and none before it; logged as its own term."""
    from warpcatch.tasks.registry import make_task

    n = 4
    task = make_task("catch", n, seed=2, switch_time=(2.0, 2.0), action_rate_penalty=0.5, graph=False)
    task.reset(seed=2)
    rng = np.random.default_rng(0)
    prev_a, prev_after, total = np.zeros((n, 6)), np.zeros(n, bool), np.zeros(n)
    charged = 0
    for _ in range(30):
        a = rng.uniform(-1, 1, (n, 22)).astype(np.float32)
        r = task.step(a)
        assert not r.done.any()
        after = r.info["switched"]
        step = r.info["reward/action_rate"] - total  # this step's term (the episode's sum so far)
        total = r.info["reward/action_rate"].copy()
        want = np.where(after & prev_after, -0.5 * np.linalg.norm(a[:, :6].astype(np.float64) - prev_a, axis=1), 0.0)
        np.testing.assert_allclose(step, want, atol=1e-5)
        charged += int((after & prev_after).sum())
        prev_a, prev_after = np.where(after[:, None], a[:, :6], prev_a), after.copy()
    assert charged > 20  # the switch came early in every world


def test_action_latency_delivers_each_episodes_commands_its_ticks_late():
    """CatchConfig.action_latency (ours, robustness training): what the simulator receives at a
    tick is what the task computed ``latency`` ticks before, drawn per world and episode from
    [low, high]; until then the arm is still and the hand open, again after each reset."""
    from warpcatch.tasks.registry import make_task

    n = 6
    task = make_task("catch", n, seed=3, action_latency=(0, 2), episode_time=0.4, graph=False)
    computed, applied = [], []
    controls, set_twist, set_fingers = task._controls, task.sim.set_twist, task.sim.set_fingers

    def record_controls(action):
        out = controls(action)
        computed.append((np.array(out[0], np.float64), np.array(out[1], np.float64)))
        return out

    task._controls = record_controls
    task.sim.set_twist = lambda tw: (applied.append([np.array(tw, np.float64)]), set_twist(tw))
    task.sim.set_fingers = lambda f: (applied[-1].append(np.array(f, np.float64)), set_fingers(f))
    try:
        lat_first = None
        rng = np.random.default_rng(0)
        steps = task.max_episode_steps
        for k in range(steps + 3):  # into the second episode
            if k == 0:
                task.reset(seed=3)
                lat_first = task.latency.copy()
            r = task.step(rng.uniform(-1, 1, (n, task.act_dim)).astype(np.float32))
            if k == steps - 1:
                assert r.done.all()
                lat_second = task.latency.copy()
        assert set(lat_first.tolist()) == {0, 1, 2}, lat_first
        moving = np.abs(np.array([c[0] for c in computed])).max(axis=(0, 2)) > 0
        assert moving.sum() >= n - 1  # the reaching commands move the hand (a world may have no target yet)
        for k in range(len(applied)):
            ep_k = k if k < steps else k - steps  # the tick within its episode
            lat = lat_first if k < steps else lat_second
            for w in range(n):
                tw, f = applied[k][0][w], applied[k][1][w]
                if ep_k < lat[w]:  # nothing has arrived yet: still, open
                    np.testing.assert_array_equal(tw, 0.0)
                    np.testing.assert_array_equal(f, task.hand_open.astype(np.float32))
                else:
                    np.testing.assert_array_equal(tw, computed[k - lat[w]][0][w])
                    np.testing.assert_array_equal(f, computed[k - lat[w]][1][w].astype(np.float32))  # as sent
    finally:
        task.close()
    # off by default: no delay line, the task's draws unchanged
    plain = make_task("catch", 2, seed=3, episode_time=0.2, graph=False)
    assert plain._sent is None
    plain.close()


def test_arm_gain_scale_draws_each_episodes_servo_gains():
    """CatchConfig.arm_gain_scale (ours, robustness training): each reset world's arm servo kp
    and kv are the spec's times its own factor from [low, high], in the batched device model;
    a softer servo follows the same command more slowly. Off by default: the model unbatched."""
    from warpcatch.tasks.registry import make_task

    n = 4
    task = make_task("catch", n, seed=1, arm_gain_scale=(0.3, 1.0), episode_time=0.3, graph=False)
    plain = make_task("catch", n, seed=1, episode_time=0.3, graph=False)
    try:
        sim, act = task.sim, task.sim.scene.arm_act
        s = sim.arm_gain.copy()
        assert ((s >= 0.3) & (s <= 1.0)).all() and len(set(s.round(6))) == n
        gain, bias = sim.m.actuator_gainprm.numpy(), sim.m.actuator_biasprm.numpy()
        kp, kv = sim.mjm.actuator_gainprm[act, 0], -sim.mjm.actuator_biasprm[act, 2]
        np.testing.assert_allclose(gain[:, act, 0], s[:, None] * kp, rtol=1e-5)
        np.testing.assert_allclose(-bias[:, act, 1], s[:, None] * kp, rtol=1e-5)
        np.testing.assert_allclose(-bias[:, act, 2], s[:, None] * kv, rtol=1e-5)
        hand = sim.scene.hand_act
        np.testing.assert_allclose(gain[:, hand, 0], np.tile(sim.mjm.actuator_gainprm[hand, 0], (n, 1)), rtol=1e-6)
        assert plain.sim.m.actuator_gainprm.shape[0] == 1  # not batched when off
        # the same twist for both: the softer servos lag more behind the commanded joint speed
        tw = np.tile([0.0, 0.0, 0.8, 0.0, 0.0, 0.0], (n, 1))
        lag = {}
        for name, t in (("scaled", task), ("plain", plain)):
            t.reset(seed=1)
            for _ in range(3):
                t.sim.set_twist(tw)
                t.sim.set_fingers(np.tile(t.hand_open, (n, 1)).astype(np.float32))
                t.sim.step()
            qd = t.sim.d.qvel.numpy()[:, t.sim.scene.arm_dof]
            lag[name] = np.abs(qd - t.sim.cmd_vel.numpy()).sum(axis=1)
        assert (lag["scaled"] > lag["plain"]).all(), lag
        # a reset draws anew
        task.reset(seed=2)
        assert not np.allclose(task.sim.arm_gain, s)
    finally:
        task.close()
        plain.close()


def test_touch_sides_against_a_loop():
    from warpcatch.tasks.catch import touch_sides

    rng = np.random.default_rng(0)
    kc = rng.uniform(size=(50, 16)) < 0.1
    got = touch_sides(kc, PANDA_SIDES)
    want = [[float(any(kc[w, i] for i in range(16) if PANDA_SIDES[i] == s)) for s in range(3)] for w in range(50)]
    np.testing.assert_array_equal(got, want)


def test_the_touch_observation_is_the_simulators_key_point_contacts():
    """observe_touch: S_g 42 wide, its last 3 the sides whose key-point links touch the object."""
    from warpcatch.tasks.catch import touch_sides
    from warpcatch.tasks.registry import make_task

    task = make_task("catch", 4, seed=2, after_switch="scripted", switch_time=(0.15, 0.15), observe_touch=True)
    obs = task.reset(seed=2)
    assert task.obs_dim == obs.shape[1] == 42
    seen = 0
    for _ in range(60):
        obs = task.step(np.zeros((4, task.act_dim), np.float32)).obs
        want = touch_sides(task.sim.views["kp_link_contact"], task.kp_side)
        np.testing.assert_array_equal(obs[:, -3:], want)
        seen += int(want.any())
    assert seen, "no throw touched the hand: the test saw nothing"


def test_a_curriculum_changes_the_noise_levels_at_the_next_reset_and_nothing_else():
    """CatchTask.set_curriculum: obs_noise_levels (drawn at each reset) may change during
    training; a setting fixed at construction is refused in one line, a bad value too."""
    from warpcatch.errors import WarpcatchError
    from warpcatch.tasks.registry import make_task

    task = make_task("catch", 4, seed=4, obs_noise=(0.15, 15.0), obs_noise_levels=(1.0,), episode_time=0.2,
                     graph=False)
    try:
        assert (task.noise_level == 1.0).all()
        task.set_curriculum({"obs_noise_levels": (0.0,)})
        assert task.cfg.obs_noise_levels == (0.0,) and (task.noise_level == 1.0).all()  # until the next reset
        task.reset(seed=1)
        assert (task.noise_level == 0.0).all()
        with pytest.raises(WarpcatchError, match=r"^catch: catch_radius cannot change during training") as e:
            task.set_curriculum({"catch_radius": 0.9})
        assert "\n" not in str(e.value)
        with pytest.raises(WarpcatchError, match="obs_noise_levels"):
            task.set_curriculum({"obs_noise_levels": (2.0,)})
        assert task.cfg.obs_noise_levels == (0.0,)
        # back to no levels (every episode at obs_noise): the next reset is noisy again
        task.set_curriculum({"obs_noise_levels": ()})
        task.reset(seed=2)
        assert (task.noise_level == 1.0).all()
    finally:
        task.close()
