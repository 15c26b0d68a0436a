#!/usr/bin/env python3
"""Train an LSTM in PyTorch on the authors' Dataset_6000.mat with the paper's δISS penalty, import it
into issmpc, certify it, and run the paper's closed loop on the pH plant with it (docs/python.md).

    PYTHONPATH=build/python /usr/bin/python3 python/examples/torch_lstm_pipeline.py \
        --data ../shared/data/Dataset_6000.mat --out /tmp/torch_lstm
"""
import argparse
import os
import sys
import time

import matplotlib
import numpy as np
import scipy.io
import torch

import issmpc

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def delta_iss_residuals(lstm, u_max=1.0):
    """r1, r2 of the paper's δISS condition (Prop. 2) from PyTorch's weights, differentiable.

    PyTorch's gate blocks are [i; f; g; o]; the paper's σ̄ use the ∞-norm of [W u_max, U, b] and the
    residuals the induced 2-norms of U (docs/paper-notes.md#sigma-bar-norms).
    """
    n = lstm.hidden_size
    W, U = lstm.weight_ih_l0, lstm.weight_hh_l0
    b = lstm.bias_ih_l0 + lstm.bias_hh_l0
    s, norm_u = {}, {}
    for k, gate in enumerate("ifco"):
        rows = slice(k * n, (k + 1) * n)
        s[gate] = (W[rows].abs().sum(1) * u_max + U[rows].abs().sum(1) + b[rows].abs()).max()
        norm_u[gate] = torch.linalg.matrix_norm(U[rows], 2)
    sf, si, so, scc = torch.sigmoid(s["f"]), torch.sigmoid(s["i"]), torch.sigmoid(s["o"]), torch.tanh(s["c"])
    x_bound = si * scc / torch.sigmoid(-s["f"])
    scx = torch.tanh(x_bound)
    alpha = 0.25 * norm_u["f"] * x_bound + si * norm_u["c"] + 0.25 * norm_u["i"] * scc
    r1 = -1 + sf + alpha * so + 0.25 * scx * norm_u["o"] - 0.25 * sf * scx * norm_u["o"]
    r2 = 0.25 * sf * scx * norm_u["o"] - 1
    return r1, r2


def train(lstm, linear, u_n, y_n, epochs, lr, seed, log, batch=8):
    """Adam (learning rate lr → lr/100, cosine) on mini-batches of sequences of 300 samples (washout
    50), with the penalty 10·max(r + ε, 0) on both residuals, ε = 0.05 (docs/paper-notes.md#loss-sign)."""
    torch.manual_seed(seed)
    L, washout = 300, 50
    starts = np.arange(0, len(u_n) - L + 1, L // 2)
    U = torch.tensor(np.stack([u_n[s:s + L] for s in starts]))
    Y = torch.tensor(np.stack([y_n[s:s + L] for s in starts]))
    steps_per_epoch = (len(starts) + batch - 1) // batch
    opt = torch.optim.Adam(list(lstm.parameters()) + list(linear.parameters()), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs * steps_per_epoch, eta_min=lr / 100)
    history = []
    for epoch in range(epochs):
        order = torch.randperm(len(starts))
        for b in range(steps_per_epoch):
            idx = order[b * batch:(b + 1) * batch]
            opt.zero_grad()
            h, _ = lstm(U[idx])
            # PyTorch's out[t] follows input t: compare it with y(t + 1), issmpc's convention.
            mse = ((linear(h)[:, washout:-1] - Y[idx, washout + 1:]) ** 2).mean()
            r1, r2 = delta_iss_residuals(lstm)
            loss = mse + 10.0 * (torch.relu(r1 + 0.05) + torch.relu(r2 + 0.05))
            loss.backward()
            opt.step()
            sched.step()
        history.append((mse.item(), r1.item(), r2.item()))
        if log and (epoch % 50 == 0 or epoch == epochs - 1):
            print("epoch %4d  mse %.5f  r1 %+.4f  r2 %+.4f" % (epoch, mse.item(), r1.item(), r2.item()))
    return lstm, linear, np.array(history)


def fit_percent(y, y_hat):
    return 100.0 * (1.0 - np.linalg.norm(y - y_hat) / np.linalg.norm(y - y.mean()))


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data", "Dataset_6000.mat"))
    ap.add_argument("--out", default="torch_lstm", help="folder for the model, the run and the figure")
    ap.add_argument("--init", default=os.path.join(ROOT, "scenarios", "models", "ph_lstm_nx7.json"),
                    help="a model file to start from (to_torch; its normalisation is kept), or 'scratch' for a "
                         "random LSTM of --nx states normalised by the data")
    ap.add_argument("--epochs", type=int, default=None, help="default: 60 from a model, 300 from scratch")
    ap.add_argument("--nx", type=int, default=7)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)

    # 1. The network: a certified issmpc model continued in PyTorch (to_torch), or a new one.
    d = scipy.io.loadmat(a.data)
    torch.manual_seed(a.seed)
    if a.init == "scratch":
        # issmpc's normalisation (docs/paper-notes.md#normalisation): u by the plant's range, y by the
        # training split's measured range.
        norm = {"u_min": [12.5], "u_max": [17.0], "y_min": [d["Y_train"].min()], "y_max": [d["Y_train"].max()]}
        lstm = torch.nn.LSTM(1, a.nx, batch_first=True, dtype=torch.float64)
        linear = torch.nn.Linear(a.nx, 1, dtype=torch.float64)
        with torch.no_grad():
            for p in lstm.parameters():
                p.mul_(0.5)
        epochs, lr = a.epochs or 300, 1e-2
    else:
        start = issmpc.load_model(a.init)
        norm = {k: v.tolist() for k, v in start.normalization.items()}  # the weights are tied to it
        lstm, linear = issmpc.to_torch(start)
        epochs, lr = a.epochs or 60, 1e-3
        y0 = start.simulate(d["U_test"])
        print("start: %s, test FIT from a zero state %.2f %%" % (os.path.basename(a.init),
                                                               fit_percent(d["Y_test"][:, 0], y0[:, 0])))
    scale = lambda v, lo, hi: 2 * (v - lo) / (hi - lo) - 1  # noqa: E731
    u_n = scale(d["U_train"], norm["u_min"][0], norm["u_max"][0])
    y_n = scale(d["Y_train"], norm["y_min"][0], norm["y_max"][0])

    # 2. Train in PyTorch with the δISS penalty.
    t0 = time.time()
    lstm, linear, history = train(lstm, linear, u_n, y_n, epochs, lr, a.seed, log=True)
    print("trained in %.1f s" % (time.time() - t0))

    # 3. Import into issmpc and certify.
    path = os.path.join(a.out, "torch_lstm.json")
    model = issmpc.from_torch(lstm, linear, norm, sample_time_s=10.0, input_names=["q3"], output_names=["pH"],
                              path=path)
    cert = model.certify()
    print("certificate: r1 = %+.4f, r2 = %+.4f, delta_iss = %s" % (cert["r1"], cert["r2"], cert["delta_iss"]))
    y_hat = model.simulate(d["U_test"])
    print("test FIT from a zero state: %.2f %%" % fit_percent(d["Y_test"][:, 0], y_hat[:, 0]))
    if not cert["delta_iss"]:
        print("not certified: train longer (--epochs) before the closed loop", file=sys.stderr)
        return 1

    # 4. The paper's pipeline with this model instead of a trained one (scenarios/paper_ph.yaml): its
    #    mismatch bound ρ_w on the pH plant, and the closed loop.
    run = issmpc.run(os.path.join(ROOT, "scenarios", "paper_ph.yaml"),
                     set={"identification.model_file": path, "control.pairs": ["lstm_observer/ipopt", "ekf/ipopt"]},
                     results_root=os.path.join(a.out, "results"), quiet=True)
    if not run.ok:
        print("the paper's pipeline failed: " + run.message, file=sys.stderr)
        return 1
    rho = run.summary["rho_w"]
    print("mismatch bound rho_w = %.4f (normalised), %.4f pH (epsilon = %g, beta = %g)"
          % (rho["value_normalized"], rho["value_physical"], rho["epsilon"], rho["beta"]))
    for pair in run.summary["closed_loop"]["pairs"]:
        print("closed loop %-20s IAE %.1f pH*s, largest steady offset %.3f pH, %d fallbacks" %
              (pair["pair"], pair["iae"], pair["max_abs_offset"], pair["fallbacks"]))

    # 5. The figure: training, and the closed loop's input and output.
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), constrained_layout=True)
    ax[0].semilogy(history[:, 0], color="C0", label="MSE of the last mini-batch (normalised)")
    ax[0].set_xlabel("epoch")
    ax[0].set_ylabel("MSE")
    r_ax = ax[0].twinx()
    r_ax.plot(history[:, 1], color="C3", label="δISS residual r1")
    r_ax.axhline(-0.05, color="C3", linestyle=":", label="clearance −ε")
    r_ax.set_ylabel("r1 (< 0: certified)")
    lines = ax[0].get_legend_handles_labels()
    more = r_ax.get_legend_handles_labels()
    ax[0].legend(lines[0] + more[0], lines[1] + more[1], loc="upper right")
    ax[0].set_title("PyTorch training with the δISS penalty")
    for pair, table in run.closed_loop.items():
        t = table["time_s"]
        ax[1].plot(t, table["q3"], label=pair)
        ax[2].plot(t, table["pH"], label=pair)
    ax[2].plot(t, table["setpoint_pH"], "k:", label="set-point")
    ax[1].set_ylabel("q3 [mL/s]")
    ax[2].set_ylabel("pH")
    ax[2].set_xlabel("time [s]")
    ax[1].legend()
    ax[2].legend()
    ax[1].set_title("the paper's closed loop with the imported model")
    png = os.path.join(a.out, "torch_lstm_closed_loop.png")
    fig.savefig(png, dpi=90)
    print("figure: " + png)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
