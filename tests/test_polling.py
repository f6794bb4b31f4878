"""The poll grid the daemon and replay share (guardian/polling.py)."""

from guardian.polling import MAX_POLLED_GAP_US, POLL_PERIOD_US, PollSchedule


def test_polls_fall_on_whole_periods_of_the_link_clock_each_once_in_order():
    polls = PollSchedule()
    assert polls.due(1_000_250_000) == [1000.2]  # the grid instant at or before the first time seen
    assert polls.due(1_000_299_999) == []
    assert polls.due(1_000_300_000) == [1000.3]
    assert polls.due(1_000_620_000) == [1000.4, 1000.5, 1000.6]  # a late timer catches up, in order


def test_the_same_times_give_the_same_polls_whoever_asks_and_how_often():
    # The daemon asks at every timer tick and before every packet; replay only at each record.
    live, replayed = PollSchedule(), PollSchedule()
    live_polls = [p for t in range(5_000_000, 6_000_000, 7_000) for p in live.due(t)]
    replay_polls = [p for t in range(5_000_000, 6_000_000, 70_000) for p in replayed.due(t)]
    assert live_polls == replay_polls == [5.0 + k / 10 for k in range(10)]
    assert all(round(p * 1e6) % POLL_PERIOD_US == 0 for p in live_polls)


def test_a_long_silence_passes_in_one_step():
    polls = PollSchedule()
    polls.due(0)
    after = polls.due(MAX_POLLED_GAP_US + 2 * POLL_PERIOD_US)
    assert after == [(MAX_POLLED_GAP_US + 2 * POLL_PERIOD_US) / 1e6]
