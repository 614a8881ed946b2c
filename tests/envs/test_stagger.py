"""StaggeredStarts: each env's first episode cut at T - floor(i T / N), whole episodes after,
the cut steps flagged, and its countdown in its state."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from hexrl.envs import StaggeredStarts


def _ends(td) -> list[list[int]]:
    return [row.nonzero().flatten().tolist() for row in td["next", "done"].squeeze(-1)]


def test_the_first_episodes_are_cut_so_the_envs_run_out_of_phase(make_hexapod):
    env = TransformedEnv(make_hexapod(controller="open_loop", num_envs=3), StaggeredStarts(3, 333))
    td = env.rollout(800, break_when_any_done=False)
    # Offsets 0, 111, 222: first episodes of 333, 222 and 111 steps, then 333 each.
    assert _ends(td) == [[332, 665], [221, 554], [110, 443, 776]]
    shortened = td["next", "shortened"].squeeze(-1)
    assert shortened.sum(-1).tolist() == [0, 222, 111]
    assert shortened[1, :222].all() and shortened[2, :111].all()
    # Cut episodes are truncated (the time limit's kind), not terminated.
    truncated = td["next", "truncated"].squeeze(-1)
    assert truncated[1, 221] and truncated[2, 110] and not td["next", "terminated"].any()
    # After the cut, an env starts afresh: the clock restarts at 0.
    assert td["next", "observation"][2, 111, 0] == pytest.approx(0.015)


def test_the_specs_hold_and_restart_staggers_again(make_hexapod):
    stagger = StaggeredStarts(2, 333)
    fresh = {k: v.clone() for k, v in stagger.state_dict().items()}
    env = TransformedEnv(make_hexapod(controller="closed_loop", num_envs=2), stagger)
    check_env_specs(env)  # steps the envs, and so the countdown
    assert not torch.equal(stagger.state_dict()["left"], fresh["left"])
    stagger.restart()
    assert all(torch.equal(v, fresh[k]) for k, v in stagger.state_dict().items())
    assert _ends(env.rollout(200, break_when_any_done=False)) == [[], [166]]
    assert stagger.state_dict()["left"].tolist() == [333, 0]
    assert stagger.state_dict()["shortening"].tolist() == [False, False]


def test_an_episode_the_env_ends_itself_is_not_cut_and_still_flagged(make_hexapod):
    # A "first episode" longer than the env's: the env's own time limit ends it first; it
    # is still a staggered env's first episode, which learning curves leave out.
    env = TransformedEnv(make_hexapod(controller="open_loop", num_envs=2), StaggeredStarts(2, 900))
    td = env.rollout(700, break_when_any_done=False)
    assert _ends(td) == [[332, 665], [332, 665]]
    assert td["next", "shortened"][1, :333].all() and not td["next", "shortened"][1, 333:].any()


@pytest.mark.parametrize(
    ("args", "message"),
    [((0, 333), "num_envs must be >= 1, got 0"), ((4, 0), "episode_steps must be >= 1, got 0")],
)
def test_bad_arguments_are_named(args, message):
    with pytest.raises(ValueError, match=message):
        StaggeredStarts(*args)
