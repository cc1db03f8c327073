"""The recurrent DQN of Algorithm 1 line 1: sequence replay, the LSTM Q network, the learner."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from locsafe_core.rl.episode_schedule import EpisodeClock
from locsafe_core.rl.evaluation import run_episodes
from locsafe_core.rl.recurrent_dqn import RecurrentDQN, RecurrentDQNConfig, RecurrentGreedy, RecurrentQNetwork
from locsafe_core.rl.sequence_replay import SequenceReplay

GAMMA = 0.9


def _episode(steps: int, first: float, terminated: bool, obs_dim: int = 2):
    """Observations ``first, first + 1, ...`` (in every column), actions ``t % 3``, rewards ``t + 1``."""
    obs = np.repeat((first + np.arange(steps + 1, dtype=np.float32))[:, None], obs_dim, axis=1)
    return obs, np.arange(steps) % 3, np.arange(1, steps + 1, dtype=np.float32), terminated


def _replay(*episodes, capacity: int = 100) -> SequenceReplay:
    replay = SequenceReplay(capacity, 2)
    for ep in episodes:
        replay.add_episode(*ep)
    return replay


def test_sequence_targets_match_a_hand_computation():
    # one terminated episode of 4 steps (obs 0..4) and one cut by the time limit (obs 100..103)
    replay = _replay(_episode(4, 0.0, True), _episode(3, 100.0, False))
    assert replay.transitions == 7 and replay.size == 9
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(50):
        b = replay.sample(16, length=2, burn_in=1, n_steps=2, gamma=GAMMA, rng=rng)
        for i in range(16):
            obs = b.obs[i, :, 0]
            for j in range(2):
                t = b.train_index[i, j]
                start = obs[t]
                if not b.mask[i, j]:
                    continue
                terminated_ep = start < 100
                step = int(start - (0 if terminated_ep else 100))  # time step in its episode
                n_left = (4 if terminated_ep else 3) - step
                m = min(2, n_left)
                rewards = [step + 1 + k for k in range(m)]
                assert b.n_step_return[i, j] == pytest.approx(sum(GAMMA**k * r for k, r in enumerate(rewards)))
                assert b.action[i, j] == step % 3
                assert obs[b.bootstrap_index[i, j]] == start + m  # the observation m steps on
                ends_in_termination = terminated_ep and step + m == 4
                assert b.bootstrap_discount[i, j] == pytest.approx(0.0 if ends_in_termination else GAMMA**m)
                seen.add((terminated_ep, step))
            # burn-in: the window starts one step early unless the episode starts there
            first = b.obs[i, b.train_index[i, 0], 0]
            assert b.train_index[i, 0] == (0 if first in (0.0, 100.0) else 1)
    assert seen == {(True, s) for s in range(4)} | {(False, s) for s in range(3)}


def test_trained_steps_past_the_episode_end_are_masked():
    replay = _replay(_episode(2, 0.0, True), _episode(5, 100.0, True))
    b = replay.sample(64, length=4, burn_in=0, n_steps=1, gamma=GAMMA, rng=np.random.default_rng(1))
    for i in range(64):
        first = b.obs[i, b.train_index[i, 0], 0]
        left = (2 - first) if first < 100 else (5 - (first - 100))
        assert b.mask[i].tolist() == [k < left for k in range(4)]
        assert b.mask[i, 0]  # the drawn step is always a transition


def test_replay_wraps_and_survives_a_checkpoint(tmp_path):
    replay = _replay(*[_episode(3, 10.0 * k, k % 2 == 0) for k in range(5)], capacity=10)
    assert replay.size == 10 and replay.pos == 0  # 5 episodes of 4 rows in 10 rows
    assert replay.transitions == int(replay.has_transition.sum())  # the counter survives overwrites
    # windows never mix episodes: every trained step's bootstrap lies in its own episode
    b = replay.sample(32, 2, 2, 2, GAMMA, np.random.default_rng(2))
    ok = b.mask
    start = b.obs[:, :, 0][np.arange(32)[:, None], b.train_index]
    boot = b.obs[:, :, 0][np.arange(32)[:, None], b.bootstrap_index]
    assert np.all((boot[ok] // 10) == (start[ok] // 10)) and np.all(boot[ok] > start[ok])
    replay.save(tmp_path / "r.npz")
    again = SequenceReplay.load(tmp_path / "r.npz", 10)
    for name in ("obs", "action", "reward", "terminal", "has_transition", "episode"):
        assert np.array_equal(getattr(again, name), getattr(replay, name))
    with pytest.raises(ValueError, match="capacity"):
        SequenceReplay.load(tmp_path / "r.npz", 5)


def test_replay_rejects_bad_episodes():
    replay = SequenceReplay(10, 2)
    with pytest.raises(ValueError, match="observations of shape"):
        replay.add_episode(np.zeros((3, 2)), np.zeros(3), np.zeros(3), True)
    with pytest.raises(ValueError, match="non-finite"):
        replay.add_episode(np.full((2, 2), np.nan), np.zeros(1), np.zeros(1), True)
    with pytest.raises(ValueError, match="does not fit"):
        replay.add_episode(np.zeros((12, 2)), np.zeros(11), np.zeros(11), True)
    with pytest.raises(ValueError, match="no stored transition"):
        replay.sample(1, 1, 0, 1, GAMMA, np.random.default_rng(0))


def test_recurrent_network_unrolls_step_by_step_as_in_one_go():
    torch.manual_seed(0)
    net = RecurrentQNetwork(6, 4, (8,), 3)
    obs = torch.randn(2, 5, 6)
    whole, _ = net(obs)
    state, steps = None, []
    for t in range(5):
        q, state = net(obs[:, t:t + 1], state)
        steps.append(q)
    assert torch.allclose(whole, torch.cat(steps, dim=1), atol=1e-6)
    again = RecurrentQNetwork.from_state_dict(net.state_dict())
    assert (again.n_inputs, again.lstm.hidden_size) == (6, 4)
    assert torch.allclose(again(obs)[0], whole)


class CueRecall(gym.Env):
    """A memory test: a cue (+1 or -1) shows only at the first step; after
    ``delay`` blank steps a flag asks for the action matching the cue (+1 if
    right, -1 if wrong). A memoryless policy gets 0 on average."""

    def __init__(self, delay: int = 2):
        self.delay = delay
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.cue, self.t = int(self.np_random.integers(2)), 0
        return np.array([2.0 * self.cue - 1.0, 0.0], np.float32), {}

    def step(self, action):
        self.t += 1
        if self.t <= self.delay:
            return np.array([0.0, float(self.t == self.delay)], np.float32), 0.0, False, False, {}
        return np.zeros(2, np.float32), 1.0 if action == self.cue else -1.0, True, False, {}


@pytest.mark.parametrize("stored_state", [False, True])
def test_the_memory_learns_what_a_memoryless_policy_cannot(stored_state):
    config = RecurrentDQNConfig(lstm_hidden=16, hidden=(32,), learning_rate=3e-3, gamma=0.9, n_steps=1,
                                batch_size=16, sequence_length=3, burn_in=0, buffer_size=5_000,
                                learning_starts=100, stored_state=stored_state)
    agent = RecurrentDQN(2, 2, config, seed=0)
    clock = EpisodeClock(epsilon_decay=0.99, epsilon_min=0.05, target_update_episodes=5, max_episodes=500,
                         copy_target=agent.copy_target)
    agent.learn(CueRecall(), clock, seed=0)
    assert clock.episodes == 500 and clock.target_updates == 100
    result = run_episodes(RecurrentGreedy(agent.q_net), [CueRecall() for _ in range(50)], range(1000, 1050))
    assert result.returns.mean() > 0.9  # memoryless: 0 on average


def test_lockstep_evaluation_keeps_each_episodes_memory():
    # episodes of different lengths in one batch act exactly as each run alone
    from locsafe_core.envs.outdoor_nav import OutdoorNavConfig, OutdoorNavEnv

    torch.manual_seed(3)
    policy = RecurrentGreedy(RecurrentQNetwork(74, 8, (16,), 5))
    config = OutdoorNavConfig(localisation="ground_truth", max_steps=30)
    seeds = [5, 6, 7, 8]
    together = run_episodes(policy, [OutdoorNavEnv(config) for _ in seeds], seeds)
    alone = [run_episodes(policy, [OutdoorNavEnv(config)], [s]) for s in seeds]
    assert together.lengths.tolist() == [a.lengths[0] for a in alone]
    assert together.returns.tolist() == [a.returns[0] for a in alone]
    assert len(set(together.lengths.tolist())) > 1  # the batch really shrank on the way


def test_stored_states_are_the_actors_memory_and_windows_start_from_them(tmp_path):
    """R2D2's stored state: each row keeps the memory the actor had on meeting
    that observation (up to float16 storage), and a window hands out the
    state stored at its first row."""
    config = RecurrentDQNConfig(lstm_hidden=6, hidden=(8,), batch_size=8, sequence_length=3, burn_in=2,
                                buffer_size=500, learning_starts=10_000, n_steps=1, stored_state=True)
    agent = RecurrentDQN(2, 2, config, seed=2)
    agent.learn(CueRecall(delay=6), EpisodeClock(max_episodes=6, copy_target=agent.copy_target), seed=2)
    replay = agent.replay
    ep_rows = np.flatnonzero(replay.episode == 3)
    with torch.no_grad():  # the memory before each observation, unrolled from zero over the episode
        memory, _ = agent.q_net.lstm(torch.from_numpy(replay.obs[ep_rows])[None])
        cells = [torch.zeros(6)] + [agent.q_net.lstm(torch.from_numpy(replay.obs[ep_rows[:k]])[None])[1][1][0, 0]
                                    for k in range(1, len(ep_rows))]
    np.testing.assert_allclose(replay.state[ep_rows[0]], 0.0)
    np.testing.assert_allclose(replay.state[ep_rows[1:], 0], memory[0, :-1].numpy(), atol=2e-3)
    np.testing.assert_allclose(replay.state[ep_rows, 1], torch.stack(cells).numpy(), atol=2e-3)
    # a window hands out the state of its first row: give each row a state equal to its observation
    tagged = SequenceReplay(100, 2, state_dim=3)
    for first in (0.0, 100.0):
        obs, actions, rewards, terminated = _episode(5, first, True)
        tagged.add_episode(obs, actions, rewards, terminated, np.repeat(obs[:, :1, None], 3, axis=2).repeat(2, 1))
    batch = tagged.sample(32, length=2, burn_in=2, n_steps=1, gamma=0.9, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(batch.initial_state, np.broadcast_to(batch.obs[:, 0, 0, None, None], (32, 2, 3)))
    tagged.save(tmp_path / "r.npz")
    np.testing.assert_array_equal(SequenceReplay.load(tmp_path / "r.npz", 100).state, tagged.state)
    with pytest.raises(ValueError, match="stores recurrent states"):
        replay.add_episode(*_episode(2, 0.0, True))
    with pytest.raises(ValueError, match="stores no states"):
        SequenceReplay(10, 2).add_episode(*_episode(2, 0.0, True), states=np.zeros((3, 2, 6)))


def test_checkpoint_restores_the_learner_exactly(tmp_path):
    config = RecurrentDQNConfig(lstm_hidden=4, hidden=(8,), batch_size=4, sequence_length=2, burn_in=1,
                                buffer_size=500, learning_starts=10, stored_state=True)
    agent = RecurrentDQN(2, 2, config, seed=1)
    agent.learn(CueRecall(), EpisodeClock(max_episodes=10, copy_target=agent.copy_target), seed=1)
    agent.save(tmp_path)
    again = RecurrentDQN.load(tmp_path)
    assert again.num_timesteps == agent.num_timesteps == 30 and again.replay.transitions == 30
    assert again.update() == agent.update()
    for p, q in zip(agent.q_net.parameters(), again.q_net.parameters()):
        assert torch.equal(p, q)


def _learn_recording_updates(config, episodes, seed=1):
    """``config``'s learner after ``episodes`` CueRecall episodes (3 steps each), and the
    environment step after which each gradient step was taken."""
    agent = RecurrentDQN(2, 2, config, seed=seed)
    at, update = [], agent.update

    def recorded():
        at.append(agent.num_timesteps)
        return update()

    agent.update = recorded
    agent.learn(CueRecall(), EpisodeClock(max_episodes=episodes, copy_target=agent.copy_target), seed=seed)
    return agent, at


_SMALL = dict(lstm_hidden=4, hidden=(8,), batch_size=4, sequence_length=2, burn_in=1, buffer_size=500,
              learning_starts=10, stored_state=True)


def test_by_default_every_step_is_followed_by_an_update_as_in_algorithm_1():
    """Algorithm 1 lines 11-14: from ``learning_starts`` on (once an episode is
    stored, after step 3) one gradient step after each environment step; an
    explicit ``train_freq=1`` is the default bit for bit and keeps its hash."""
    from locsafe_core.repro.provenance import _hashed_dict

    default, at = _learn_recording_updates(RecurrentDQNConfig(**_SMALL), 40)
    assert default.num_timesteps == 120 and at == list(range(10, 121)) and default.updates == 111
    explicit, at_explicit = _learn_recording_updates(RecurrentDQNConfig(**_SMALL, train_freq=1), 40)
    assert at_explicit == at
    for p, q in zip(default.q_net.parameters(), explicit.q_net.parameters()):
        assert torch.equal(p, q)
    assert "train_freq" not in _hashed_dict(RecurrentDQNConfig(**_SMALL, train_freq=1))  # hashed as before it was
    assert _hashed_dict(RecurrentDQNConfig(**_SMALL, train_freq=4))["train_freq"] == 4


def test_train_freq_updates_after_every_kth_step_with_gradient_steps_each():
    """``train_freq=4``: a quarter of the updates, after steps 12, 16, ..., 120
    (counted across episodes); ``gradient_steps=2`` takes two at each."""
    quarter, at = _learn_recording_updates(RecurrentDQNConfig(**_SMALL, train_freq=4), 40)
    assert at == list(range(12, 121, 4)) and quarter.updates == 28  # 111 / 4, rounded at the ends
    double, at2 = _learn_recording_updates(RecurrentDQNConfig(**_SMALL, train_freq=4, gradient_steps=2), 40)
    assert at2 == [t for t in range(12, 121, 4) for _ in range(2)] and double.updates == 56


def test_a_checkpoint_in_the_middle_of_a_train_freq_cycle_resumes_exactly(tmp_path):
    """Stopped after 5 episodes (step 15: between updates at 12 and 16), saved,
    loaded and run on: the same updates and weights as 10 episodes straight."""
    config = RecurrentDQNConfig(**_SMALL, train_freq=4)
    whole, at_whole = _learn_recording_updates(config, 10)
    first = RecurrentDQN(2, 2, config, seed=1)
    env = CueRecall()
    clock = EpisodeClock(max_episodes=5, copy_target=first.copy_target)
    first.learn(env, clock, seed=1)
    assert first.num_timesteps == 15 and first.updates == 1
    first.save(tmp_path)
    again = RecurrentDQN.load(tmp_path)
    assert again.config == config and again.config.train_freq == 4
    resumed = EpisodeClock(max_episodes=10, copy_target=again.copy_target)
    resumed.load_state(clock.state())
    again.learn(env, resumed)
    assert again.num_timesteps == whole.num_timesteps == 30
    assert again.updates == whole.updates == len(at_whole) == 5
    for p, q in zip(whole.q_net.parameters(), again.q_net.parameters()):
        assert torch.equal(p, q)


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="sequence_length"):
        RecurrentDQNConfig(sequence_length=0)
    with pytest.raises(ValueError, match="gamma"):
        RecurrentDQNConfig(gamma=1.5)
    with pytest.raises(ValueError, match="loss"):
        RecurrentDQNConfig(loss="l1")
    with pytest.raises(ValueError, match="train_freq must be >= 1, got 0"):
        RecurrentDQNConfig(train_freq=0)
    with pytest.raises(ValueError, match="train_freq must be an integer"):
        RecurrentDQNConfig(train_freq=2.5)
