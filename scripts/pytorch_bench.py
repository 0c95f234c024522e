#!/usr/bin/env python3
"""PyTorch's side of mac-rl's benches (`benches/planning.rs`, `benches/training.rs`).

Measures, on the CPU at hand, the steps those benches time, with the same shapes (HalfCheetah
sizes: 18 states, 6 actions, embedding 10; the paper's 3 x 512 ENN), written as a PyTorch user
would write them:

- f32 GEMM 4096^3 on 1 thread and on all threads (the roofline of the benches);
- the ENN forward pass at 1024 and 8192 rows (ReLU; SiLU and tanh at 8192);
- REPTILE inner step: SGD with momentum 0.9 (lr 0.003) on the ENN and the task's embedding at
  minibatch 32, LeakyReLU, timed as a meta-iteration of k = 194 inner steps (copy of theta, fresh
  momentum, k steps, outer step) divided by k, on all threads and on 1;
- online adaptation: embedding choice (one pass of the 5 training embeddings over a window of
  16), copy of theta*, g = 5 or 70 Adam steps (lr 1e-3) on weights and embedding, the loss after;
- SAC update (twin critics, tanh-Gaussian actor, temperature, Polyak targets), [256, 256] at
  batch 256 and [128, 128] at batch 128, on 1 thread;
- one control step of random-shooting MPC and of MAC (defaults: delta cosine similarity,
  Gaussian sampler with a quarter of rows on their reference action, elites = population / 16,
  beam refill) at populations 1024 and 8192, horizons 10 and 20: one batched ENN pass per horizon
  step (MAC: the reference pass over the distinct parent states and the population's pass, then
  the cosine similarity);
- one control step of MPPI (one iteration, temperature 1, noise 0.5), of iCEM (three iterations
  from the population, shrinking by 1.25, elites = population / 16, 30 % of them kept, coloured
  noise of exponent 2, the mean scored too) and of random shooting through a K = 5 ensemble
  under TS-infinity (every sequence rolled out once per member, the members' weights stacked
  so that one batched matrix product per layer serves all five) at 1024 and 8192, horizon 10.

Each figure is the median of --reps timed repetitions after one warm-up call. Prints a table and
writes JSON (default target/pytorch-bench.json under the repository) with the figures, the torch
version, the thread counts, the CPU model and a Unix timestamp; the Rust benches print these
figures beside theirs when the file is under an hour old and from the same CPU model.

Run it through scripts/pytorch-bench.sh, which installs torch into .venv-bench/ when missing.
"""

import argparse
import copy
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

S, A, EMB, TASKS = 18, 6, 10, 5
HIDDEN = [512, 512, 512]
WINDOW = 16
K_INNER = 194
ROOT = Path(__file__).resolve().parent.parent


def cpu_model():
    """The CPU model string as the Rust benches read it: /proc/cpuinfo's first `model name`."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name") and ":" in line:
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def median_secs(fn, reps):
    """Median seconds of `reps` calls of `fn` after one warm-up call."""
    fn()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


ACTIVATIONS = {
    "relu": nn.ReLU,
    "leaky_relu": lambda: nn.LeakyReLU(0.01),
    "silu": nn.SiLU,
    "tanh": nn.Tanh,
}


def mlp(sizes, activation):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


class Enn:
    """The ENN: inputs (normalised state, action) and the task embedding, normalised delta out."""

    def __init__(self, activation, gen):
        self.net = mlp([S + A + EMB] + HIDDEN + [S], activation)
        self.emb = torch.randn(TASKS, EMB, generator=gen) * 0.1
        # Normaliser statistics of the benches' random data: states and actions uniform in
        # [-1, 1), next states within 0.1 of the states.
        x = torch.rand(2000, S + A, generator=gen) * 2 - 1
        d = torch.rand(2000, S, generator=gen) * 0.2 - 0.1
        self.in_mean, self.in_std = x.mean(0), x.std(0)
        self.d_mean, self.d_std = d.mean(0), d.std(0)

    def predict(self, net, h, s, a):
        """Next states of rows (s, a) through `net` with embedding `h` (residual, denormalised)."""
        x = (torch.cat([s, a], 1) - self.in_mean) / self.in_std
        x = torch.cat([x, h.expand(s.shape[0], EMB)], 1)
        return s + net(x) * self.d_std + self.d_mean


def random_transitions(n, gen):
    s = torch.rand(n, S, generator=gen) * 2 - 1
    a = torch.rand(n, A, generator=gen) * 2 - 1
    s2 = s + torch.rand(n, S, generator=gen) * 0.2 - 0.1
    return s, a, s2


def prepare(enn, s, a, s2):
    """Normalised inputs and delta targets, as the model trains on them."""
    x = (torch.cat([s, a], 1) - enn.in_mean) / enn.in_std
    y = (s2 - s - enn.d_mean) / enn.d_std
    return x, y


# ---------------------------------------------------------------- cases


def gemm_case(threads, reps):
    n = 4096
    a = torch.randn(n, n)
    b = torch.randn(n, n)
    c = torch.empty(n, n)
    torch.set_num_threads(threads)
    secs = median_secs(lambda: torch.mm(a, b, out=c), reps)
    return {"ms": secs * 1e3, "gflops": 2 * n**3 / secs / 1e9, "threads": threads}


def forward_case(threads, reps, n, activation):
    gen = torch.Generator().manual_seed(1)
    enn = Enn(activation, gen)
    s = torch.sin(torch.arange(n * S, dtype=torch.float32) * 0.37).view(n, S)
    a = torch.cos(torch.arange(n * A, dtype=torch.float32) * 0.11).view(n, A)
    h = enn.emb[1]
    torch.set_num_threads(threads)

    def step():
        with torch.inference_mode():
            enn.predict(enn.net, h, s, a)

    return {"ms": median_secs(step, reps) * 1e3, "threads": threads}


def reptile_case(threads, reps, k):
    gen = torch.Generator().manual_seed(2)
    enn = Enn("leaky_relu", gen)
    theta = enn.net
    phi = copy.deepcopy(theta)
    data = [prepare(enn, *random_transitions(2000, gen)) for _ in range(TASKS)]
    h = torch.zeros(EMB, requires_grad=True)
    it = [0]
    torch.set_num_threads(threads)

    def meta_iteration():
        task = it[0] % TASKS
        it[0] += 1
        x_all, y_all = data[task]
        with torch.no_grad():
            for p, q in zip(phi.parameters(), theta.parameters()):
                p.copy_(q)
            h.copy_(enn.emb[task])
        opt = torch.optim.SGD(list(phi.parameters()) + [h], lr=0.003, momentum=0.9)
        for _ in range(k):
            idx = torch.randint(0, x_all.shape[0], (32,), generator=gen)
            x = torch.cat([x_all[idx], h.expand(32, EMB)], 1)
            loss = F.mse_loss(phi(x), y_all[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        alpha = 0.5
        with torch.no_grad():
            for p, q in zip(theta.parameters(), phi.parameters()):
                p.add_(q - p, alpha=alpha)
            enn.emb[task] += alpha * (h - enn.emb[task])

    secs = median_secs(meta_iteration, reps) / k
    return {"ms": secs * 1e3, "threads": threads, "inner_steps": k}


def adapt_case(threads, reps, g):
    gen = torch.Generator().manual_seed(3)
    enn = Enn("leaky_relu", gen)
    theta = enn.net
    phi = copy.deepcopy(theta)
    win = random_transitions(WINDOW, gen)
    torch.set_num_threads(threads)

    def adapt():
        x, y = prepare(enn, *win)
        with torch.no_grad():
            rows = torch.cat([x.repeat(TASKS, 1), enn.emb.repeat_interleave(WINDOW, 0)], 1)
            pred = theta(rows).view(TASKS, WINDOW, S)
            best = int(((pred - y) ** 2).mean((1, 2)).argmin())
            for p, q in zip(phi.parameters(), theta.parameters()):
                p.copy_(q)
        h = enn.emb[best].clone().requires_grad_(True)
        opt = torch.optim.Adam(list(phi.parameters()) + [h], lr=1e-3)
        for _ in range(g):
            loss = F.mse_loss(phi(torch.cat([x, h.expand(WINDOW, EMB)], 1)), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        with torch.no_grad():
            F.mse_loss(phi(torch.cat([x, h.expand(WINDOW, EMB)], 1)), y)

    return {"ms": median_secs(adapt, reps) * 1e3, "threads": threads, "steps": g}


LN_2PI = math.log(2 * math.pi)
LOG_STD = (-5.0, 2.0)


def squash(out, eps):
    """Tanh-Gaussian sample and its log-probability, log-std bounded by tanh as ours."""
    mean, raw = out[:, :A], out[:, A:]
    lo, hi = LOG_STD
    log_std = 0.5 * (hi - lo) * torch.tanh(raw) + 0.5 * (hi + lo)
    u = mean + log_std.exp() * eps
    a = torch.tanh(u)
    log_det = 2 * (math.log(2) - u - F.softplus(-2 * u))
    logp = (-0.5 * eps * eps - log_std - 0.5 * LN_2PI - log_det).sum(1)
    return a, logp


def sac_case(threads, reps, hidden, n):
    torch.manual_seed(4)
    gen = torch.Generator().manual_seed(5)
    actor = mlp([S, hidden, hidden, 2 * A], "relu")
    q1 = mlp([S + A, hidden, hidden, 1], "relu")
    q2 = mlp([S + A, hidden, hidden, 1], "relu")
    q1_t, q2_t = copy.deepcopy(q1), copy.deepcopy(q2)
    log_alpha = torch.zeros((), requires_grad=True)
    opts = [
        torch.optim.Adam(m.parameters(), lr=3e-4) for m in (actor, q1, q2)
    ] + [torch.optim.Adam([log_alpha], lr=3e-4)]
    actor_opt, q1_opt, q2_opt, alpha_opt = opts

    def uniform(*shape, scale):
        return (torch.rand(*shape, generator=gen) * 2 - 1) * scale

    obs, act = uniform(n, S, scale=2.0), uniform(n, A, scale=1.0)
    rew, next_obs = uniform(n, scale=1.0), uniform(n, S, scale=2.0)
    term = torch.zeros(n)
    noise_next, noise_pi = uniform(n, A, scale=1.5), uniform(n, A, scale=1.5)
    gamma, tau, target_entropy = 0.99, 0.005, -float(A)
    actor_params = list(actor.parameters())
    torch.set_num_threads(threads)

    def update():
        alpha = log_alpha.detach().exp()
        with torch.no_grad():
            a2, logp2 = squash(actor(next_obs), noise_next)
            sa2 = torch.cat([next_obs, a2], 1)
            soft = torch.min(q1_t(sa2), q2_t(sa2)).squeeze(1) - alpha * logp2
            y = rew + gamma * (1 - term) * soft
        sa = torch.cat([obs, act], 1)
        for q, opt in ((q1, q1_opt), (q2, q2_opt)):
            loss = F.mse_loss(q(sa).squeeze(1), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        # The actor's loss through the updated critics; only the actor's gradients are formed.
        a, logp = squash(actor(obs), noise_pi)
        sa = torch.cat([obs, a], 1)
        actor_loss = (alpha * logp - torch.min(q1(sa), q2(sa)).squeeze(1)).mean()
        actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=actor_params)
        actor_opt.step()
        alpha_loss = -(log_alpha * (logp.detach().mean() + target_entropy))
        alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            for tgt, src in ((q1_t, q1), (q2_t, q2)):
                for pt, p in zip(tgt.parameters(), src.parameters()):
                    pt.mul_(1 - tau).add_(p, alpha=tau)

    return {"ms": median_secs(update, reps) * 1e3, "threads": threads}


def reward(s, a, s2):
    """The benches' task: forward velocity minus control cost."""
    return (s2[:, 0] - s[:, 0]) / 0.05 - 0.05 * (a * a).sum(1)


def planner_env(seed):
    gen = torch.Generator().manual_seed(seed)
    enn = Enn("relu", gen)
    obs = torch.sin(torch.arange(S, dtype=torch.float32) * 0.1)
    return gen, enn, obs


def rollout_returns(enn, h, obs, acts):
    """Discounted returns of the sequences `acts` (horizon x n x A) from `obs`."""
    horizon, n = acts.shape[0], acts.shape[1]
    s = obs.expand(n, S)
    ret = torch.zeros(n)
    discount = 1.0
    for t in range(horizon):
        s2 = enn.predict(enn.net, h, s, acts[t])
        ret += discount * reward(s, acts[t], s2)
        discount *= 0.99
        s = s2
    return ret


def mpc_case(threads, reps, n, horizon):
    gen, enn, obs = planner_env(6)
    h = enn.emb[1]
    torch.set_num_threads(threads)

    def plan():
        with torch.inference_mode():
            acts = torch.rand(horizon, n, A, generator=gen) * 2 - 1
            ret = rollout_returns(enn, h, obs, acts)
            return acts[0, int(ret.argmax())]

    return {"ms": median_secs(plan, reps) * 1e3, "threads": threads}


def mac_case(threads, reps, n, horizon):
    gen, enn, obs = planner_env(7)
    h_ref, h = enn.emb[0], enn.emb[1]
    elites = n // 16
    n_ref = round(n * 0.25)
    ema, init_std, min_std = 0.1, 0.5, 0.05
    dist = {}
    torch.set_num_threads(threads)

    def policy(s):
        return torch.tanh(s[:, :A]).clamp(-1, 1)

    def plan():
        with torch.inference_mode():
            unique = obs.view(1, S)
            parent = torch.zeros(n, dtype=torch.long)
            score = torch.zeros(n)
            hist = torch.zeros(n, horizon, A)
            discount = 1.0
            for t in range(horizon):
                a_ref = policy(unique)
                s_ref = enn.predict(enn.net, h_ref, unique, a_ref)
                states = unique[parent]
                if not dist:
                    dist["mean"] = a_ref[0].repeat(horizon, 1)
                    dist["std"] = torch.full((horizon, A), init_std)
                centre = dist["mean"][t].expand(n, A).clone()
                centre[:n_ref] = a_ref[parent[:n_ref]]
                noise = torch.randn(n, A, generator=gen)
                acts = (centre + dist["std"][t] * noise).clamp(-1, 1)
                nxt = enn.predict(enn.net, h, states, acts)
                r = reward(states, acts, nxt)
                sim = F.cosine_similarity(
                    (nxt - states) / enn.d_std, (s_ref[parent] - states) / enn.d_std, dim=1
                )
                score += discount * (sim + 0.1 * r)
                discount *= 0.99
                hist[:, t] = acts
                top = torch.topk(score, elites).indices
                if t + 1 < horizon:
                    unique = nxt[top]
                    j = torch.arange(n) % elites
                    parent = j
                    score = score[top[j]]
                    hist = hist[top[j]]
            seqs = hist[top]
            mean = (1 - ema) * dist["mean"] + ema * seqs.mean(0)
            std = ((1 - ema) * dist["std"] + ema * seqs.std(0, unbiased=False)).clamp(min=min_std)
            dist["mean"] = torch.roll(mean, -1, 0)
            dist["std"] = torch.roll(std, -1, 0)
            return hist[top[0], 0]

    return {"ms": median_secs(plan, reps) * 1e3, "threads": threads}


def mppi_case(threads, reps, n, horizon):
    gen, enn, obs = planner_env(8)
    h = enn.emb[1]
    mean = torch.zeros(horizon, A)
    torch.set_num_threads(threads)

    def plan():
        nonlocal mean
        with torch.inference_mode():
            acts = (mean[:, None] + 0.5 * torch.randn(horizon, n, A, generator=gen)).clamp(-1, 1)
            ret = rollout_returns(enn, h, obs, acts)
            w = torch.softmax((ret - ret.max()) / 1.0, 0)
            new = (w[None, :, None] * acts).sum(1)
            mean = torch.cat([new[1:], torch.zeros(1, A)])
            return new[0]

    return {"ms": median_secs(plan, reps) * 1e3, "threads": threads}


def coloured_noise(beta, horizon, rows, gen):
    """Noise with power spectrum 1/f^beta along the horizon, unit variance per step."""
    freqs = torch.fft.rfftfreq(horizon)
    freqs[0] = freqs[1]
    scale = freqs ** (-beta / 2)
    re = torch.randn(rows, A, freqs.shape[0], generator=gen) * scale
    im = torch.randn(rows, A, freqs.shape[0], generator=gen) * scale
    x = torch.fft.irfft(torch.complex(re, im), n=horizon)
    x = x / x.std(-1, keepdim=True).clamp(min=1e-6)
    return x.permute(2, 0, 1)


def icem_case(threads, reps, n, horizon):
    gen, enn, obs = planner_env(9)
    h = enn.emb[1]
    elites, iterations, decay, keep, alpha = n // 16, 3, 1.25, 0.3, 0.1
    kept_n = round(keep * elites)
    state = {"mean": torch.zeros(horizon, A), "kept": None}
    torch.set_num_threads(threads)

    def plan():
        with torch.inference_mode():
            mean, std = state["mean"], torch.full((horizon, A), 0.5)
            kept = state["kept"]
            best, best_ret = None, -math.inf
            for i in range(iterations):
                rows = max(round(n / decay**i), 2 * elites)
                acts = (mean[:, None] + std[:, None] * coloured_noise(2.0, horizon, rows, gen))
                parts = [acts.clamp(-1, 1)]
                if kept is not None:
                    parts.append(kept)
                if i + 1 == iterations:
                    parts.append(mean[:, None])
                acts = torch.cat(parts, 1)
                ret = rollout_returns(enn, h, obs, acts)
                top = torch.topk(ret, elites).indices
                el = acts[:, top]
                mean = alpha * mean + (1 - alpha) * el.mean(1)
                std = alpha * std + (1 - alpha) * el.std(1, unbiased=False)
                kept = el[:, :kept_n]
                if ret[top[0]] > best_ret:
                    best, best_ret = el[:, 0], float(ret[top[0]])
            state["mean"] = torch.cat([mean[1:], torch.zeros(1, A)])
            state["kept"] = torch.cat([kept[1:], torch.zeros(1, kept_n, A)])
            return best[0]

    return {"ms": median_secs(plan, reps) * 1e3, "threads": threads}


def ensemble_case(threads, reps, n, horizon, k=5):
    gen, enn, obs = planner_env(10)
    h = enn.emb[1]
    # K members' weights stacked per layer, as ensemble libraries hold them, so that one
    # batched product (baddbmm) per layer evaluates every member on its particles.
    sizes = [S + A + EMB] + HIDDEN + [S]
    weights = [torch.randn(k, sizes[i], sizes[i + 1], generator=gen) / math.sqrt(sizes[i])
               for i in range(len(sizes) - 1)]
    biases = [torch.zeros(k, 1, sizes[i + 1]) for i in range(len(sizes) - 1)]
    torch.set_num_threads(threads)

    def predict(s, a):
        x = (torch.cat([s, a], 2) - enn.in_mean) / enn.in_std
        x = torch.cat([x, h.expand(k, s.shape[1], EMB)], 2)
        for i, (w, b) in enumerate(zip(weights, biases)):
            x = torch.baddbmm(b, x, w)
            if i + 1 < len(weights):
                x = F.relu(x)
        return s + x * enn.d_std + enn.d_mean

    def plan():
        with torch.inference_mode():
            acts = torch.rand(horizon, n, A, generator=gen) * 2 - 1
            s = obs.expand(k, n, S)
            ret = torch.zeros(k, n)
            discount = 1.0
            for t in range(horizon):
                a = acts[t].expand(k, n, A)
                s2 = predict(s, a)
                ret += discount * ((s2[..., 0] - s[..., 0]) / 0.05 - 0.05 * (a * a).sum(2))
                discount *= 0.99
                s = s2
            return acts[0, int(ret.mean(0).argmax())]

    return {"ms": median_secs(plan, reps) * 1e3, "threads": threads}


# ---------------------------------------------------------------- main


def cases(all_threads, quick):
    k = 5 if quick else K_INNER
    yield "gemm_4096_1t", "f32 GEMM 4096^3, 1 thread", lambda r: gemm_case(1, r)
    yield "gemm_4096", f"f32 GEMM 4096^3, {all_threads} threads", lambda r: gemm_case(
        all_threads, r
    )
    for n, act in ((1024, "relu"), (8192, "relu"), (8192, "silu"), (8192, "tanh")):
        yield f"forward_{n}_{act}", f"ENN forward n={n} {act}", (
            lambda r, n=n, act=act: forward_case(all_threads, r, n, act)
        )
    for t in sorted({all_threads, 1}, reverse=True):
        suffix = "" if t == all_threads else "_1t"
        yield f"reptile_inner{suffix}", f"REPTILE inner step 3x512 b32, {t} thr", (
            lambda r, t=t: reptile_case(t, r, k)
        )
    for g in (5, 70):
        yield f"adapt_g{g}", f"adaptation o 16, g {g}", lambda r, g=g: adapt_case(
            all_threads, r, g
        )
    for hidden, n in ((256, 256), (128, 128)):
        yield f"sac_{hidden}_b{n}", f"SAC update [{hidden}, {hidden}] batch {n}, 1 thr", (
            lambda r, hidden=hidden, n=n: sac_case(1, r, hidden, n)
        )
    for n, hz in ((1024, 10), (1024, 20), (8192, 10), (8192, 20)):
        yield f"mpc_{n}_h{hz}", f"MPC step n={n} H={hz}", (
            lambda r, n=n, hz=hz: mpc_case(all_threads, r, n, hz)
        )
        yield f"mac_{n}_h{hz}", f"MAC step n={n} H={hz}", (
            lambda r, n=n, hz=hz: mac_case(all_threads, r, n, hz)
        )
    for n in (1024, 8192):
        yield f"mppi_{n}_h10", f"MPPI step n={n} H=10", (
            lambda r, n=n: mppi_case(all_threads, r, n, 10)
        )
        yield f"icem_{n}_h10", f"iCEM step n={n} H=10", (
            lambda r, n=n: icem_case(all_threads, r, n, 10)
        )
        yield f"ensemble5_{n}_h10", f"MPC K=5 TS-inf n={n} H=10", (
            lambda r, n=n: ensemble_case(all_threads, r, n, 10)
        )


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smoke run: 1 repetition, k = 5")
    p.add_argument("--reps", type=int, default=None, help="timed repetitions (default 7)")
    p.add_argument(
        "--out",
        type=Path,
        default=ROOT / "target" / "pytorch-bench.json",
        help="JSON output (default target/pytorch-bench.json)",
    )
    p.add_argument("--only", default="", help="run only the cases whose key contains this")
    args = p.parse_args()
    reps = args.reps if args.reps is not None else (1 if args.quick else 7)
    if reps < 1:
        p.error("--reps must be at least 1")
    all_threads = os.cpu_count() or 1
    default_threads = torch.get_num_threads()
    figures = {}
    cpu = cpu_model()
    print(f"== PyTorch {torch.__version__} on {cpu}, {all_threads} threads "
          f"(median of {reps} after one warm-up) ==")
    for key, label, run in cases(all_threads, args.quick):
        if args.only not in key:
            continue
        fig = run(reps)
        figures[key] = fig
        extra = f"  {fig['gflops']:7.1f} GFLOP/s" if "gflops" in fig else ""
        print(f"{label:<40} {fig['ms']:10.3f} ms{extra}", flush=True)
    doc = {
        "format": 1,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "cpu": cpu,
        "threads_all": all_threads,
        "torch_default_threads": default_threads,
        "reps": reps,
        "quick": args.quick,
        "timestamp": int(time.time()),
        "figures": figures,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    sys.exit(main())
