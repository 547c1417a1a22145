#!/usr/bin/env python3
"""PPO update throughput: ours (burn, flex CPU backend) against the same
network and loss in PyTorch, same shapes, same machine, same run.

    python3 bench/ppo_vs_torch.py [preset] [skill] [repeats]

The PyTorch side mirrors hlpo_rl::nets (ResNet9 with GroupNorm, a masked
LSTM/GRU stepped over the 32-step sequence, actor and critic heads),
hlpo_rl::ppo's loss (clipped surrogate, clipped value loss, entropy) and
the optimiser (global-norm clip 0.5, AdamW lr 2.5e-4). PyTorch runs on 2
threads; ours on one (burn-flex is built without its `rayon` feature:
BENCHMARKS.md says why).
Prints samples/s of each and the ratio ours / PyTorch (medians)."""

import json
import subprocess
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

preset = sys.argv[1] if len(sys.argv) > 1 else "cpu-small"
skill = sys.argv[2] if len(sys.argv) > 2 else "pointnav"
repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 7
torch.set_num_threads(2)

# The presets (hlpo-rl/src/presets.rs), written out for the skills here.
PRESETS = {
    ("cpu-small", "pointnav"): dict(c=4, w=40, h=30, base=8, compress=16, visual=128, vec=3, hidden=128, layers=2, rnn="lstm", envs=8),
    ("cpu-small", "explore"): dict(c=4, w=40, h=30, base=8, compress=16, visual=128, vec=4, hidden=128, layers=2, rnn="gru", envs=8),
    ("cpu-small", "reacher"): dict(c=2, w=32, h=24, base=8, compress=16, visual=128, vec=4, hidden=128, layers=1, rnn="lstm", envs=8),
    ("paper", "pointnav"): dict(c=4, w=160, h=120, base=32, compress=32, visual=512, vec=3, hidden=512, layers=2, rnn="lstm", envs=22),
}
P = PRESETS[(preset, skill)]
T = 32
N = P["envs"] // 2  # one of the two mini-batches


def conv(cin, cout, k, s):
    return nn.Conv2d(cin, cout, k, stride=s, padding=k // 2, bias=False)


class Block(nn.Module):
    def __init__(self, cin, cout, s, g):
        super().__init__()
        self.c1, self.n1 = conv(cin, cout, 3, s), nn.GroupNorm(g, cout)
        self.c2, self.n2 = conv(cout, cout, 3, 1), nn.GroupNorm(g, cout)
        self.short = None
        if cin != cout or s != 1:
            self.short = nn.Sequential(conv(cin, cout, 1, s), nn.GroupNorm(g, cout))

    def forward(self, x):
        y = F.relu(self.n1(self.c1(x)))
        y = self.n2(self.c2(y))
        return F.relu(y + (self.short(x) if self.short is not None else x))


class Net(nn.Module):
    def __init__(self):
        super().__init__()
        b, g = P["base"], max(P["base"] // 2, 1)
        self.stem, self.stem_n = conv(P["c"], b, 3, 2), nn.GroupNorm(g, b)
        self.blocks = nn.Sequential(Block(b, b, 1, g), Block(b, 2 * b, 2, g), Block(2 * b, 4 * b, 2, g), Block(4 * b, 8 * b, 2, g))
        self.compress = conv(8 * b, P["compress"], 1, 1)
        fw, fh = P["w"], P["h"]
        for _ in range(4):
            fw, fh = -(-fw // 2), -(-fh // 2)
        self.visual = nn.Linear(P["compress"] * fw * fh, P["visual"])
        self.vector = nn.Linear(P["vec"], 32)
        self.action = nn.Embedding(5, 32)
        h, gates = P["hidden"], 4 if P["rnn"] == "lstm" else 3
        ins = [P["visual"] + 64] + [h] * (P["layers"] - 1)
        self.inp = nn.ModuleList(nn.Linear(i, gates * h) for i in ins)
        self.st = nn.ModuleList(nn.Linear(h, gates * h) for _ in ins)
        self.actor, self.critic = nn.Linear(h, 4), nn.Linear(h, 1)

    def forward(self, frames, vectors, prev, masks, state):
        x = F.relu(self.stem_n(self.stem(frames)))
        x = F.relu(self.compress(self.blocks(x)))
        x = F.relu(self.visual(x.flatten(1)))
        x = torch.cat([x, F.relu(self.vector(vectors)), self.action(prev)], 1)
        h = P["hidden"]
        per = 2 * h if P["rnn"] == "lstm" else h
        layer_state = [state[:, l * per:(l + 1) * per] for l in range(P["layers"])]
        outs = []
        for t in range(T):
            m = masks[t].unsqueeze(1)
            inp = x[t * N:(t + 1) * N]
            for l in range(P["layers"]):
                s = layer_state[l] * m
                if P["rnn"] == "lstm":
                    hx, cx = s[:, :h], s[:, h:]
                    g = self.inp[l](inp) + self.st[l](hx)
                    i, f = g[:, :h].sigmoid(), g[:, h:2 * h].sigmoid()
                    c_new, o = g[:, 2 * h:3 * h].tanh(), g[:, 3 * h:].sigmoid()
                    c = f * cx + i * c_new
                    hy = o * c.tanh()
                    layer_state[l] = torch.cat([hy, c], 1)
                else:
                    gi, gh = self.inp[l](inp), self.st[l](s)
                    r = (gi[:, :h] + gh[:, :h]).sigmoid()
                    z = (gi[:, h:2 * h] + gh[:, h:2 * h]).sigmoid()
                    n = (gi[:, 2 * h:] + r * gh[:, 2 * h:]).tanh()
                    hy = (1 - z) * n + z * s
                    layer_state[l] = hy
                inp = hy
            outs.append(inp)
        core = torch.cat(outs, 0)
        return self.actor(core), self.critic(core).squeeze(1)


def torch_bench():
    torch.manual_seed(1)
    net = Net()
    opt = torch.optim.AdamW(net.parameters(), lr=2.5e-4, eps=1e-5, weight_decay=0.01)
    rows = T * N
    frames = torch.rand(rows, P["c"], P["h"], P["w"])
    vectors = torch.rand(rows, P["vec"])
    prev = torch.ones(rows, dtype=torch.long)
    masks = torch.ones(T, N)
    per = (2 if P["rnn"] == "lstm" else 1) * P["hidden"] * P["layers"]
    state = torch.zeros(N, per)
    actions = torch.ones(rows, 1, dtype=torch.long)
    old_lp, old_v = torch.full((rows,), -1.3), torch.zeros(rows)
    adv, ret = torch.ones(rows), torch.ones(rows)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        logits, values = net(frames, vectors, prev, masks, state)
        lp = F.log_softmax(logits, 1)
        ratio = (lp.gather(1, actions).squeeze(1) - old_lp).exp()
        action_loss = -torch.min(ratio * adv, ratio.clamp(0.8, 1.2) * adv).mean()
        clipped = old_v + (values - old_v).clamp(-0.2, 0.2)
        value_loss = 0.5 * torch.max((values - ret) ** 2, (clipped - ret) ** 2).mean()
        entropy = -(lp.exp() * lp).sum(1).mean()
        loss = action_loss + 0.5 * value_loss - 0.01 * entropy
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(net.parameters(), 0.5)
        opt.step()
        rates.append(rows / (time.perf_counter() - t0))
    n_params = sum(p.numel() for p in net.parameters())
    return sorted(rates)[len(rates) // 2], n_params


out = subprocess.run(
    ["cargo", "run", "--release", "-q", "-p", "hlpo-rl", "--example", "ppo_update_bench", "--", preset, skill, str(repeats)],
    check=True, capture_output=True, text=True,
).stdout
print(out.strip())
ours = float(out.split("update ")[1].split(" samples/s")[0])
theirs, n_params = torch_bench()
print(f"PyTorch {torch.__version__} ({n_params} parameters): update {theirs:.0f} samples/s")
print(json.dumps({"preset": preset, "skill": skill, "ours_samples_per_s": round(ours), "torch_samples_per_s": round(theirs), "ratio": round(ours / theirs, 3)}))
