"""Outcomes say what happened: creep is not a catch, a bounce ends a contact, a ball
that strikes the robot's body before the paddle is ``blocked``."""

import dataclasses

import numpy as np
import pytest

from paddlecatch.ball.physics import ContactEvent
from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.configure import build_system
from paddlecatch.episode import run_episode
from paddlecatch.outcome import CREEP_ACCEL, classify, contact_runs, creep_acceleration, summarize


@pytest.fixture(scope="module")
def side_ideal():
    return run_episode(build_system("ideal"), get_scenario("side"))


def test_a_ball_creeping_on_a_tilted_face_is_not_caught():
    # stop the arm once the face is within 0.3 deg of level: the ball then slides
    # down the frictionless face at up to g sin(0.3 deg) = 51 mm/s^2
    system = build_system("ideal", overrides={"controller": {"level_tilt": np.deg2rad(0.3)}})
    ep = run_episode(system, get_scenario("side"))
    outcome, reason, _ = classify(ep)
    assert creep_acceleration(ep) > CREEP_ACCEL
    assert outcome == "dropped" and "creeps" in reason


def test_a_level_face_holds_the_ball_without_creep(side_ideal):
    outcome, _, details = classify(side_ideal)
    assert outcome == "caught" and details["contacts"] == 1
    assert creep_acceleration(side_ideal) < CREEP_ACCEL
    tilt = np.degrees(np.arccos(side_ideal.tip_rot[-1, 2, 2]))
    assert tilt < np.degrees(side_ideal.system.controller.level_tilt) + 1e-9


def test_a_bounce_ends_a_contact():
    contact = np.zeros(100, bool)
    contact[10:14] = True  # a touch that bounces at row 13 ...
    contact[16:40] = True  # ... and lands again 2 ms later: a second contact
    events = np.zeros(100, np.int8)
    events[13] = ContactEvent.BOUNCE
    assert contact_runs(contact, 1e-3, events) == [(10, 13), (16, 39)]
    # a short lift-off without a bounce does not split the touch
    assert contact_runs(contact, 1e-3) == [(10, 39)]


@pytest.mark.parametrize("name", ["short-drop", "gentle-toss"])
def test_contacts_and_bounces_agree_after_rebounds(name):
    ep = run_episode(build_system("panda"), get_scenario(name))
    s = summarize(ep)
    assert s["bounces"] >= 1  # these bounce within Franka's limits (see the README)
    assert s["bounces"] <= s["contacts"] - (1 if s["outcome"] == "caught" else 0)


def test_a_ball_that_strikes_the_body_first_is_blocked(side_ideal):
    # the same episode, with a touch of panda_link3 recorded before the first contact
    first = int(np.flatnonzero(side_ideal.paddle_gap <= 0.0)[0])
    gap = np.array(side_ideal.body_gap)
    part = np.array(side_ideal.body_part)
    gap[first - 50] = -1e-3
    part[first - 50] = 1
    ep = dataclasses.replace(side_ideal, body_gap=gap, body_part=part,
                             body_parts=("panda_link2", "panda_link3"))
    outcome, reason, _ = classify(ep)
    assert outcome == "blocked"
    assert "panda_link3" in reason and f"{ep.t[first - 50]:.3f}" in reason
    # and after first contact, a touch of the body is a drop
    gap[first - 50], gap[first + 100] = np.inf, -1e-3
    part[first + 100] = 0
    ep = dataclasses.replace(ep, body_gap=gap, body_part=part)
    outcome, reason, _ = classify(ep)
    assert outcome == "dropped" and "panda_link2" in reason
