#!/usr/bin/env python3
"""The Python PyTorch baseline of bench_train: the same 2-layer ReLU LSTM (32 then 2 units, the
cells written the same way as models/networks.cc: one input projection for all steps, then h @ W_hh
per step), dropout 0.1, RMSprop (lr 1e-3, alpha 0.9, eps 1e-7), Keras-style class-weighted cross
entropy, shuffled mini-batches, and a validation pass per epoch, on the data bench_train saved.
Prints one JSON line: {"epoch_seconds": [...]}. Run by bench_train; not a test."""
import argparse
import json
import time

import torch
import torch.nn.functional as F


class Layer(torch.nn.Module):
    def __init__(self, inp, hid):
        super().__init__()
        self.h = hid
        self.w_ih = torch.nn.Parameter(torch.empty(4 * hid, inp))
        self.w_hh = torch.nn.Parameter(torch.empty(4 * hid, hid))
        self.b_ih = torch.nn.Parameter(torch.zeros(4 * hid))
        self.b_hh = torch.nn.Parameter(torch.zeros(4 * hid))
        torch.nn.init.xavier_uniform_(self.w_ih)
        torch.nn.init.orthogonal_(self.w_hh)
        with torch.no_grad():
            self.b_ih[hid:2 * hid] = 1.0

    def forward(self, x, sequence):
        n, steps, inp = x.shape
        H = self.h
        xp = torch.addmm(self.b_ih + self.b_hh, x.reshape(n * steps, inp), self.w_ih.t()).view(n, steps, 4 * H)
        whh_t = self.w_hh.t()
        outs = []
        h = c = None
        for t in range(steps):
            gx = xp[:, t]
            gates = gx if t == 0 else torch.addmm(gx, h, whh_t)
            ifg = torch.sigmoid(gates[:, :2 * H])
            i, f = ifg[:, :H], ifg[:, H:]
            cand = torch.relu(gates[:, 2 * H:3 * H])
            o = torch.sigmoid(gates[:, 3 * H:])
            c = i * cand if t == 0 else f * c + i * cand
            h = o * torch.relu(c)
            if sequence:
                outs.append(h)
        return torch.stack(outs, 1) if sequence else h


class Net(torch.nn.Module):
    def __init__(self, features):
        super().__init__()
        self.l1 = Layer(features, 32)
        self.l2 = Layer(32, 2)

    def forward(self, x):
        s = F.dropout(self.l1(x, True), 0.1, self.training)
        return self.l2(s, False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--epochs", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(1)
    x = torch.load(a.data + ".x.pt")
    y = torch.load(a.data + ".y.pt")
    xv = torch.load(a.data + ".xv.pt")
    yv = torch.load(a.data + ".yv.pt")
    net = Net(x.shape[2])
    opt = torch.optim.RMSprop(net.parameters(), lr=1e-3, alpha=0.9, eps=1e-7)
    n = x.shape[0]
    counts = torch.bincount(y, minlength=2).double()
    cw = (n / (2 * counts)).float()
    times = []
    for _ in range(a.epochs):
        start = time.perf_counter()
        net.train()
        perm = torch.randperm(n)
        for s in range(0, n, a.batch):
            idx = perm[s:s + a.batch]
            xb, yb = x.index_select(0, idx), y.index_select(0, idx)
            opt.zero_grad()
            nll = F.cross_entropy(net(xb), yb, reduction="none")
            loss = (cw.index_select(0, yb) * nll).mean()
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            for s in range(0, xv.shape[0], 4096):
                net(xv[s:s + 4096])
        times.append(time.perf_counter() - start)
    print(json.dumps({"epoch_seconds": times}))


if __name__ == "__main__":
    main()
