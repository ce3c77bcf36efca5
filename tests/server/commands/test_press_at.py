"""The habit options the commands spell out match the simulated operator's lists."""

from __future__ import annotations

import argparse


def _choices(*command: str, option: str = "--press-at") -> set[str]:
    """The choices of a ``tandem`` subcommand's `option`, from the real parser."""
    from server.cli import build_parser

    parser = build_parser()
    for word in command:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[word]
    action = next(a for a in parser._actions if option in a.option_strings)
    return set(action.choices)


def test_the_commands_offer_every_press_point_and_no_other() -> None:
    # The commands spell the choices out (importing the operator package would slow every
    # `tandem` start); this keeps them in step with the operator's own list.
    from clients.sim_operator.assisted import HOLD_POINTS, PRESS_POINTS

    assert _choices("eval", "modes") == set(PRESS_POINTS)
    assert _choices("collect", "switcher") == set(PRESS_POINTS)
    assert _choices("eval", "modes", option="--neural-hold-at") == set(HOLD_POINTS)


def test_collect_switcher_can_have_the_operators_form_the_hand_on_the_way_in() -> None:
    from server.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["collect", "switcher"]).preshape_on_reach is False
    assert parser.parse_args(["collect", "switcher", "--preshape-on-reach"]).preshape_on_reach
    assert not parser.parse_args(["eval", "modes"]).preshape_on_reach
    assert parser.parse_args(["eval", "modes", "--preshape-on-reach"]).preshape_on_reach


def test_both_commands_take_the_press_lead_in_seconds() -> None:
    from server.cli import build_parser

    parser = build_parser()
    # Recordings press ahead (what the switcher needs to learn the arrival); the operator of
    # the assist-manual cells presses on sight, as in the Table I runs before the option.
    assert parser.parse_args(["collect", "switcher"]).press_lead == 0.2
    assert parser.parse_args(["eval", "modes"]).press_lead == 0.0
    for command in (["collect", "switcher"], ["eval", "modes"]):
        assert parser.parse_args([*command, "--press-lead", "0.3"]).press_lead == 0.3
