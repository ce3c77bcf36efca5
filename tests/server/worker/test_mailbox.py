"""The worker inbox: the latest sample wins, intents and commands are all kept in order."""

from __future__ import annotations

from protocol import ControllerInput, Intent, Pose
from server.worker.mailbox import InputMailbox
from server.worker.messages import Command, OperatorIntent, OperatorPresence, OperatorSample


def sample(seq: int) -> OperatorSample:
    return OperatorSample(ControllerInput(seq=seq, t=0.0, pose=Pose(p=[0, 0, 0])), float(seq))


def test_latest_sample_wins_and_stays_until_replaced() -> None:
    mailbox = InputMailbox()
    for seq in range(1, 6):
        mailbox.deliver(sample(seq))
    first = mailbox.take()
    assert first.sample is not None and first.sample.message.seq == 5
    assert mailbox.replaced_samples == 4
    again = mailbox.take()  # nothing new: the loop still sees the latest (its age says stale)
    assert again.sample is first.sample and mailbox.replaced_samples == 4


def test_intents_and_commands_are_each_delivered_once_in_order() -> None:
    mailbox = InputMailbox()
    for seq in (1, 2, 3):
        mailbox.deliver(OperatorIntent(Intent(seq=seq, t=0.0, intent="reset"), 0.0))
        mailbox.deliver(sample(seq))
    mailbox.deliver(Command("pause", 7))
    batch = mailbox.take()
    assert [i.message.seq for i in batch.intents] == [1, 2, 3]
    assert [c.request_id for c in batch.commands] == [7]
    empty = mailbox.take()
    assert empty.intents == [] and empty.commands == []


def test_a_disconnect_forgets_the_sample_and_server_eof_is_reported() -> None:
    mailbox = InputMailbox()
    mailbox.deliver(sample(1))
    mailbox.deliver(OperatorPresence(False, connection_id=1))
    batch = mailbox.take()
    assert batch.sample is None and [p.connected for p in batch.presence] == [False]
    mailbox.mark_server_gone()
    assert mailbox.take().server_gone
