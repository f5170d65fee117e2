"""The FIFO delay line: a delay is a shifted copy, with the pre-history in front."""

import numpy as np
import pytest

from quadattitude import DelayLine

DT = 0.001


@pytest.mark.parametrize("delay_s", [0.0, 0.001, 0.05, 0.1, 0.3])
def test_applied_sequence_is_command_sequence_shifted_by_N(delay_s):
    N = int(round(delay_s / DT))
    rng = np.random.default_rng(0)
    cmds = rng.normal(size=(700, 3))
    history = rng.normal(size=(N, 3))
    line = DelayLine(delay_s, control_dt=DT)
    line.reset(history)
    applied = np.array([line.push(u) for u in cmds])
    expected = np.concatenate([history, cmds])[: len(cmds)]
    np.testing.assert_array_equal(applied, expected)
    assert line.delay_steps == N


def test_default_prehistory_is_zero_and_zero_delay_passes_through():
    line = DelayLine(0.003, control_dt=DT, n_inputs=1)
    out = [float(line.push([k + 1.0])[0]) for k in range(6)]
    assert out == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]
    through = DelayLine(0.0, control_dt=DT)
    u = np.array([1.0, -2.0, 3.0])
    np.testing.assert_array_equal(through.push(u), u)


def test_in_flight_lists_pending_commands_oldest_first():
    line = DelayLine(0.003, control_dt=DT, n_inputs=1)
    for k in range(5):
        line.push([float(k)])
    np.testing.assert_array_equal(line.in_flight()[:, 0], [2.0, 3.0, 4.0])
    assert float(line.push([5.0])[0]) == 2.0


def test_batch_with_per_stream_delays_is_a_shifted_copy_per_stream():
    delays = [0.0, 0.002, 0.005]
    rng = np.random.default_rng(1)
    cmds = rng.normal(size=(50, 3, 3))
    histories = [rng.normal(size=(round(d / DT), 3)) for d in delays]
    line = DelayLine(delays, control_dt=DT, batch_size=3)
    line.reset(histories)
    applied = np.array([line.push(u) for u in cmds])
    for b, h in enumerate(histories):
        expected = np.concatenate([h, cmds[:, b]])[:50]
        np.testing.assert_array_equal(applied[:, b], expected)
    np.testing.assert_array_equal(line.delay_steps, [0, 2, 5])


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("delays, batch", [(0.004, None), ([0.001, 0.004], 2)])
def test_a_copied_line_is_a_shifted_copy_of_its_own_commands(how, delays, batch):
    """push and in_flight read views of the ring; a copy's views must view the copy's ring
    (numpy copies a view as an array of its own), for one stream and for mixed delays."""
    import copy
    import pickle

    rng = np.random.default_rng(2)
    shape = (3,) if batch is None else (batch, 3)
    cmds = rng.normal(size=(12, *shape))
    line = DelayLine(delays, control_dt=DT, batch_size=batch)
    ref = [line.push(u) for u in cmds[:6]]
    twin = copy.deepcopy(line) if how == "deepcopy" else pickle.loads(pickle.dumps(line))
    ref += [line.push(u) for u in cmds[6:]]
    got = [twin.push(u) for u in cmds[6:]]
    np.testing.assert_array_equal(got, ref[6:])
    if batch is None:
        np.testing.assert_array_equal(twin.in_flight(), line.in_flight())
        np.testing.assert_array_equal(got[4:], cmds[6:8])  # N = 4: the commands of steps 6, 7


def test_reset_restarts_the_line():
    line = DelayLine(0.002, control_dt=DT, n_inputs=1)
    for k in range(4):
        line.push([float(k)])
    line.reset()
    assert float(line.push([9.0])[0]) == 0.0


@pytest.mark.parametrize(
    "delay_s, fragment",
    [
        (-0.01, "must be >= 0 s, got -0.01"),
        (float("nan"), "must be finite"),
        (float("inf"), "must be finite"),
        (0.0105, "nearest valid delays: 0.01 s and 0.011 s"),
        ("0.1", "must be a number of seconds"),
    ],
)
def test_invalid_delays_raise_value_error_naming_value_and_nearest(delay_s, fragment):
    with pytest.raises(ValueError, match="delay") as info:
        DelayLine(delay_s, control_dt=DT)
    assert fragment in str(info.value)


def test_float_round_off_in_delays_is_accepted():
    # 0.3 / 0.001 = 299.99999999999994 in binary floating point
    assert DelayLine(0.3, control_dt=DT).delay_steps == 300
    assert DelayLine(0.1 + 0.2, control_dt=DT).delay_steps == 300


def test_bad_history_and_command_shapes_are_rejected():
    line = DelayLine(0.002, control_dt=DT)
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        line.reset(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        line.reset(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match=r"command must have shape \(3,\)"):
        line.push(np.zeros(4))
