#!/usr/bin/env python3
# PyTorch reference for `swarm bench train`: the same Transformer actor, Transformer
# mixer and QMIX train step as swarm-learn (learn/src/nets/*.rs, learn/src/learner.rs),
# timed on synthetic batches so the Rust (burn) numbers have a baseline to compare with.
# Run by hand only (see README.md next to this file); never part of CI or the tests.
"""PyTorch mirror of the swarm-learn train step and acting forward pass.

Everything follows the Rust code op by op:

* the encoder is learn/src/nets/encoder.rs: its last block computes only the tokens
  the caller reads (--full-last-block: all of them, as burn's own encoder does);
  each block is a hand-written copy of burn 0.22.1's TransformerEncoderLayer (post-norm,
  separate query/key/value/output linears with biases, padding mask filled with
  burn's min_float -1e4 before the softmax, ReLU feed-forward, LayerNorm eps 1e-5,
  no dropout), not torch.nn.TransformerEncoder;
* every Linear keeps torch's default init, which is burn's default
  (U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weight and bias);
* Adam has burn's defaults (betas 0.9/0.999, eps 1e-5, no weight decay), the global
  gradient norm is clipped at 10, the target networks are soft-updated with tau 0.01.

Prints one JSON line, e.g.
  {"framework": "pytorch", "full_last_block": false, "torch": "2.x", "threads": 1, "agents": 12, "batch": 8,
   "seq_len": 10, "params": 135173, "train_step_ms": ..., "act_ms": ...}
"""

import argparse
import copy
import json
import math
import time

import torch
import torch.nn.functional as F
from torch import nn

# learn/configs/default.toml [network] and [train].
D = 64
HEADS = 4
BLOCKS = 2
FF = 128
GAMMA = 0.99
LR = 5e-4
GRAD_CLIP = 10.0
TARGET_TAU = 0.01
AGENT_LOSS_WEIGHT = 1.0
# burn AdamConfig defaults.
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-5
# burn TransformerEncoderConfig / MultiHeadAttentionConfig defaults.
LAYER_NORM_EPS = 1e-5
MIN_FLOAT = -1.0e4

# swarm-sim: observation row features (paper profile, obs_reload = false), the flags
# that mark a seen row, global-state row features, macro-actions, hyper tokens.
OBS_FEATURES = 8
FLAG_FEATURES = slice(5, 8)
STATE_FEATURES = 5
N_MACRO = 4
HYPER_TOKENS = 3
# --full-last-block: compute every token in the last block too (the layout of burn's
# TransformerEncoder, which swarm-learn used before its own encoder).
FULL_LAST_BLOCK = False


class EncoderLayer(nn.Module):
    """burn::nn::transformer::TransformerEncoderLayer with norm_first = false."""

    def __init__(self, d, ff, heads):
        super().__init__()
        self.heads = heads
        self.d_k = d // heads
        # MultiHeadAttention: four d x d linears, all with biases (burn's defaults).
        self.query = nn.Linear(d, d)
        self.key = nn.Linear(d, d)
        self.value = nn.Linear(d, d)
        self.output = nn.Linear(d, d)
        # PositionWiseFeedForward: d -> ff -> d, both with biases.
        self.linear_inner = nn.Linear(d, ff)
        self.linear_outer = nn.Linear(ff, d)
        self.norm_1 = nn.LayerNorm(d, eps=LAYER_NORM_EPS)
        self.norm_2 = nn.LayerNorm(d, eps=LAYER_NORM_EPS)

    def _heads(self, x, linear):
        b, l, _ = x.shape
        return linear(x).reshape(b, l, self.heads, self.d_k).transpose(1, 2)

    def forward(self, x, mask_pad=None, queries=None):
        # The first `queries` tokens attend over all l tokens (learn/src/nets/encoder.rs).
        b, l, d = x.shape
        queries = l if queries is None else queries
        x_q = x[:, :queries]
        q = self._heads(x_q, self.query) / math.sqrt(self.d_k)
        k = self._heads(x, self.key)
        v = self._heads(x, self.value)
        scores = q.matmul(k.transpose(-2, -1))
        if mask_pad is not None:
            scores = scores.masked_fill(mask_pad.reshape(b, 1, 1, l), MIN_FLOAT)
        weights = torch.softmax(scores, dim=3)
        context = weights.matmul(v).transpose(1, 2).reshape(b, queries, d)
        x = self.norm_1(x_q + self.output(context))
        x = x + self.linear_outer(F.relu(self.linear_inner(x)))
        return self.norm_2(x)


class Encoder(nn.Module):
    """learn/src/nets/encoder.rs: the last block computes only the first `keep` tokens
    (the ones the caller reads), unless FULL_LAST_BLOCK (--full-last-block) is set."""

    def __init__(self):
        super().__init__()
        self.layers = nn.ModuleList(EncoderLayer(D, FF, HEADS) for _ in range(BLOCKS))

    def forward(self, x, mask_pad=None, keep=None):
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x, mask_pad, keep if i == last and not FULL_LAST_BLOCK else None)
        return x[:, :keep] if keep is not None else x


class TransformerActor(nn.Module):
    """learn/src/nets/actor.rs."""

    def __init__(self):
        super().__init__()
        self.embed = nn.Linear(OBS_FEATURES, D)
        self.encoder = Encoder()
        self.q_head = nn.Linear(D, N_MACRO)

    def forward(self, h, obs):
        # h [B, d], obs [B, I, n_f] -> (h_new [B, d], q [B, 4])
        b = obs.shape[0]
        unseen = obs[:, :, FLAG_FEATURES].sum(2) <= 0.0
        hidden_pad = torch.zeros(b, 1, dtype=torch.bool)
        pad = torch.cat([hidden_pad, unseen], 1)
        tokens = torch.cat([h.unsqueeze(1), self.embed(obs)], 1)
        out = self.encoder(tokens, pad, keep=1)
        h_new = out[:, 0]
        return h_new, self.q_head(h_new)


class TransformerMixer(nn.Module):
    """learn/src/nets/mixer.rs."""

    def __init__(self):
        super().__init__()
        self.state_embed = nn.Linear(STATE_FEATURES, D)
        self.encoder = Encoder()
        self.b2_head = nn.Linear(D, 1)

    def forward(self, q, h, hyper, state):
        # q [B, N], h [B, N, d], hyper [B, 3, d], state [B, I, s] -> (Q_tot [B], hyper [B, 3, d])
        b, n = q.shape
        tokens = torch.cat([h, hyper, self.state_embed(state)], 1)
        out = self.encoder(tokens, keep=n + HYPER_TOKENS)
        w1 = out[:, :n].abs()  # [B, N, d]
        b1 = out[:, n : n + 1]  # [B, 1, d]
        w2 = out[:, n + 1 : n + 2].abs()  # [B, 1, d]
        b2 = F.relu(self.b2_head(out[:, n + 2 : n + 3]))  # [B, 1, 1]
        hidden = F.elu(q.unsqueeze(1).matmul(w1) + b1, alpha=1.0)  # [B, 1, d]
        q_tot = (hidden * w2).sum(2, keepdim=True) + b2  # [B, 1, 1]
        next_hyper = out[:, n : n + HYPER_TOKENS]
        return q_tot.reshape(b), next_hyper


class Nets(nn.Module):
    def __init__(self):
        super().__init__()
        self.actor = TransformerActor()
        self.mixer = TransformerMixer()


class Learner:
    """learn/src/learner.rs: online and target nets, Adam, global-norm clip, soft update."""

    def __init__(self):
        self.nets = Nets()
        self.target = copy.deepcopy(self.nets)
        self.target.requires_grad_(False)
        self.optim = torch.optim.Adam(self.nets.parameters(), lr=LR, betas=ADAM_BETAS, eps=ADAM_EPS)
        self.updates = 0

    def params(self):
        return sum(p.numel() for p in self.nets.parameters())

    def train_step(self, batch):
        loss, stats = self.loss(batch)
        self.optim.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.nets.parameters(), GRAD_CLIP).item()
        self.optim.step()
        self.updates += 1
        with torch.no_grad():
            for t, p in zip(self.target.parameters(), self.nets.parameters()):
                t.mul_(1.0 - TARGET_TAU).add_(p, alpha=TARGET_TAU)
        stats["grad_norm"] = grad_norm
        return stats

    def loss(self, batch):
        b, t, n, d = batch["b"], batch["t"], batch["n"], batch["d"]
        steps = t + 1
        nf, sf = OBS_FEATURES, STATE_FEATURES
        rows = batch["obs_len"] // nf
        srows = batch["state_len"] // sf
        # Learner::loss uploads the batch's host vectors; clone() stands for that copy.
        obs = batch["obs"].clone().reshape(b, steps, n, rows, nf)
        state = batch["state"].clone().reshape(b, steps, srows, sf)
        decided = batch["decided"].clone().reshape(b, steps, n)
        alive = batch["alive"].clone().reshape(b, steps, n).float()
        actions = batch["actions"].clone().reshape(b, steps, n)
        avail = batch["avail"].clone().reshape(b, steps, n, N_MACRO)
        h0 = batch["h_in"].clone().reshape(b * n, d)

        # 1. Actor unrolls (online and target) over all points.
        def unroll(actor):
            h_in = h0
            h_out = None
            qs, hs = [], []
            for k in range(steps):
                if h_out is not None:
                    dec = decided[:, k].reshape(b * n, 1)
                    h_in = torch.where(dec, h_out, h_in)
                o = obs[:, k].reshape(b * n, rows, nf)
                h_new, q = actor(h_in, o)
                qs.append(q.reshape(b, 1, n, N_MACRO))
                hs.append(h_new.reshape(b, 1, n, d))
                h_out = h_new
            return torch.cat(qs, 1), torch.cat(hs, 1)  # [b, steps, n, 4], [b, steps, n, d]

        q_all, h_all = unroll(self.nets.actor)
        with torch.no_grad():
            tq_all, th_all = unroll(self.target.actor)

        # Q of the taken (or held) macro-actions, zero for dead agents.
        q_taken = q_all.gather(3, actions.unsqueeze(3)).squeeze(3) * alive

        # 3. Next actions: online argmax among avail for deciders, held actions otherwise.
        masked = q_all.detach().masked_fill(~avail, -1e9)
        greedy = masked.argmax(3)
        next_actions = torch.where(decided, greedy, actions)
        tq_next = tq_all.gather(3, next_actions.unsqueeze(3)).squeeze(3) * alive

        # 2. Mixer unrolls (hyper tokens zero at the start of a sequence).
        def mix(mixer, q, h):
            hyper = torch.zeros(b, HYPER_TOKENS, D)
            totals = []
            for k in range(steps):
                q_tot, hyper = mixer(q[:, k], h[:, k], hyper, state[:, k])
                totals.append(q_tot.reshape(b, 1))
            return torch.cat(totals, 1)  # [b, steps]

        q_tot = mix(self.nets.mixer, q_taken, h_all)
        with torch.no_grad():
            tq_tot = mix(self.target.mixer, tq_next, th_all)

        # Targets over the first T points.
        reward = batch["reward"].clone().reshape(b, steps)[:, :t]
        tau = batch["tau"].clone().reshape(b, steps)[:, :t]
        discount = (tau * math.log(GAMMA)).exp()  # gamma_tau = true
        not_done = (~batch["terminal"].reshape(b, steps)[:, :t]).float()
        valid = batch["valid"].reshape(b, steps)[:, :t].float()
        y = (reward + discount * not_done * tq_tot[:, 1 : t + 1]).detach()
        td = (q_tot[:, :t] - y) * valid
        count = valid.sum().clamp_min(1.0)
        td_loss = td.pow(2).sum() / count

        # 4. Per-agent loss for the agents that decided.
        dec_t = decided[:, :t].float() * valid.unsqueeze(2)
        y_i = (reward.unsqueeze(2) + (discount * not_done).unsqueeze(2) * tq_next[:, 1 : t + 1]).detach()
        td_i = (q_taken[:, :t] - y_i) * dec_t
        agent_loss = td_i.pow(2).sum() / dec_t.sum().clamp_min(1.0)
        loss = td_loss + agent_loss * AGENT_LOSS_WEIGHT
        # The Rust step reads the three scalars back too.
        stats = {"loss": loss.item(), "td_loss": td_loss.item(), "agent_loss": agent_loss.item()}
        return loss, stats


def synthetic_obs(lead, n):
    """Observations [*lead, 2N, n_f]: the self row always seen, ~half the others seen;
    seen rows have positions/velocities in [-1, 1], vitality in [0, 1] and one flag
    (is_self, is_ally or is_enemy by row); unseen rows are all zero (as in swarm-sim)."""
    rows = 2 * n
    obs = torch.zeros(*lead, rows, OBS_FEATURES)
    seen = torch.rand(*lead, rows) < 0.5
    seen[..., 0] = True
    obs[..., 0:4] = torch.rand(*lead, rows, 4) * 2.0 - 1.0
    obs[..., 4] = torch.rand(*lead, rows)
    obs[..., 0, 5] = 1.0
    obs[..., 1:n, 6] = 1.0
    obs[..., n:, 7] = 1.0
    return obs * seen.unsqueeze(-1).float()


def synthetic_batch(b, t, n):
    """A batch in the layout of learn/src/buffer.rs `Batch` (flat, row-major)."""
    steps = t + 1
    rows = 2 * n
    state = torch.rand(b, steps, rows, STATE_FEATURES) * 2.0 - 1.0
    state[..., 4] = torch.rand(b, steps, rows)
    return {
        "b": b,
        "t": t,
        "n": n,
        "d": D,
        "obs_len": rows * OBS_FEATURES,
        "state_len": rows * STATE_FEATURES,
        "obs": synthetic_obs((b, steps, n), n).reshape(-1),
        "actions": torch.randint(0, N_MACRO, (b * steps * n,), dtype=torch.int64),
        "decided": torch.rand(b * steps * n) < 0.5,
        "alive": torch.ones(b * steps * n, dtype=torch.bool),
        "avail": torch.ones(b * steps * n * N_MACRO, dtype=torch.bool),
        "state": state.reshape(-1),
        "h_in": torch.randn(b * n * D),
        "reward": torch.randn(b * steps) * 10.0,
        "tau": torch.randint(1, 21, (b * steps,)).float(),
        "terminal": torch.zeros(b * steps, dtype=torch.bool),
        "valid": torch.ones(b * steps, dtype=torch.bool),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=12, help="N blue agents (v12: 12)")
    parser.add_argument("--batch", type=int, default=8, help="sequences per update")
    parser.add_argument("--seq-len", type=int, default=10, help="T trained decision points (T + 1 unrolled)")
    parser.add_argument("--steps", type=int, default=5, help="timed train steps after one warm-up")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    parser.add_argument(
        "--full-last-block",
        action="store_true",
        help="compute every token in the last encoder block (burn TransformerEncoder's layout)",
    )
    args = parser.parse_args()
    global FULL_LAST_BLOCK
    FULL_LAST_BLOCK = args.full_last_block
    for name in ("agents", "batch", "seq_len", "steps", "threads"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1")

    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    n = args.agents
    learner = Learner()
    batch = synthetic_batch(args.batch, args.seq_len, n)

    learner.train_step(batch)  # warm-up
    started = time.perf_counter()
    for _ in range(args.steps):
        learner.train_step(batch)
    train_ms = (time.perf_counter() - started) * 1000.0 / args.steps

    # Acting: one no-grad forward pass for all N agents of a decision point.
    actor = learner.nets.actor
    h = torch.zeros(n, D)
    obs = synthetic_obs((n,), n)

    def act():
        with torch.no_grad():
            h_new, q = actor(h.clone(), obs.clone())
        return h_new.clone(), q.clone()

    act()
    reps = 20
    started = time.perf_counter()
    for _ in range(reps):
        act()
    act_ms = (time.perf_counter() - started) * 1000.0 / reps

    print(
        json.dumps(
            {
                "framework": "pytorch",
                "full_last_block": FULL_LAST_BLOCK,
                "torch": torch.__version__,
                "threads": torch.get_num_threads(),
                "agents": n,
                "batch": args.batch,
                "seq_len": args.seq_len,
                "params": learner.params(),
                "train_step_ms": train_ms,
                "act_ms": act_ms,
            }
        )
    )


if __name__ == "__main__":
    main()
