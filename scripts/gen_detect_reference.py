#!/usr/bin/env python3
"""Reference vectors for nsrl-detect's statistics.

Writes crates/nsrl-detect/tests/data/reference.json (statistics) and
crates/nsrl-detect/tests/data/river_streams.json (Page-Hinkley and ADWIN
alarm indices from river). Every number comes from a named reference:

* Welch: scipy.stats.ttest_ind(a, b, equal_var=False) (statistic, df, pvalue)
* Wasserstein-1/-2: POT ot.emd2 with uniform weights and Euclidean
  (W1) or squared Euclidean (W2, then sqrt) ground cost
* MMD^2 (unbiased, RBF exp(-d^2/(2 s^2))) and the median heuristic: a direct
  NumPy evaluation of the formula
* weighted MMD^2: direct NumPy evaluation
* k-NN KL (Wang, Kulkarni & Verdu 2009): scipy.spatial.cKDTree
* Dirichlet likelihood-ratio statistic: MLEs by scipy.optimize.minimize
  (L-BFGS-B on log alpha) and log-likelihoods by scipy.stats.dirichlet.logpdf
* BOCPD (Adams & MacKay 2007, Normal-Gamma per dimension): the recursion
  written out in NumPy with scipy.stats.t.logpdf
* Page-Hinkley and ADWIN: river.drift (version recorded in the output)

Run from the repository root: python3 scripts/gen_detect_reference.py

river 0.27 replaced the Cython ADWIN (river <= 0.21, adwin_c.pyx) by a Rust
one that cuts earlier on some streams. nsrl ports the Cython algorithm, so the
alarm indices of river 0.21 are added with a second run under that version:

    python3 -m venv /tmp/river021 && /tmp/river021/bin/pip install river==0.21.0
    /tmp/river021/bin/python scripts/gen_detect_reference.py --add-river-alarms
"""
import json
import os
import random

import numpy as np
import ot
import river
import scipy
from river import drift
from scipy import optimize, special, stats
from scipy.spatial import cKDTree

OUT = os.path.join("crates", "nsrl-detect", "tests", "data")
rng = np.random.default_rng(20261214)


def welch_cases():
    cases = []
    for na, nb, shift, sb in [(10, 12, 0.5, 2.0), (5, 40, -1.0, 0.3), (64, 64, 0.1, 1.0), (3, 3, 2.0, 1.0)]:
        a = rng.normal(0, 1, na)
        b = rng.normal(shift, sb, nb)
        r = stats.ttest_ind(a, b, equal_var=False)
        cases.append({"a": a.tolist(), "b": b.tolist(), "statistic": float(r.statistic),
                      "df": float(r.df), "p_value": float(r.pvalue)})
    return cases


def mmd2_unbiased(x, y, sigma):
    def k(a, b):
        d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
        return np.exp(-d2 / (2 * sigma ** 2))
    n, m = len(x), len(y)
    kxx, kyy, kxy = k(x, x), k(y, y), k(x, y)
    return ((kxx.sum() - np.trace(kxx)) / (n * (n - 1)) + (kyy.sum() - np.trace(kyy)) / (m * (m - 1))
            - 2 * kxy.mean())


def median_heuristic(z):
    d = np.sqrt(((z[:, None, :] - z[None, :, :]) ** 2).sum(-1))
    iu = np.triu_indices(len(z), 1)
    return float(np.median(d[iu]))


def mmd_cases():
    cases = []
    for n, m, d, shift, sigma in [(30, 25, 4, 0.5, None), (20, 20, 2, 0.0, 0.7), (50, 40, 3, 1.0, None)]:
        x = rng.normal(0, 1, (n, d))
        y = rng.normal(shift, 1, (m, d))
        s = median_heuristic(np.vstack([x, y])) if sigma is None else sigma
        cases.append({"x": x.tolist(), "y": y.tolist(), "bandwidth": sigma, "sigma": s,
                      "mmd2": float(mmd2_unbiased(x, y, s))})
    return cases


def wmmd_cases():
    cases = []
    for n, m, d in [(15, 20, 2), (30, 30, 3)]:
        x = rng.normal(0, 1, (n, d))
        y = rng.normal(0.5, 1, (m, d))
        wx = rng.uniform(0.1, 1, n)
        wy = rng.uniform(0.1, 1, m)
        sigma = 1.3
        a, b = wx / wx.sum(), wy / wy.sum()
        def k(p, q):
            return np.exp(-((p[:, None, :] - q[None, :, :]) ** 2).sum(-1) / (2 * sigma ** 2))
        v = a @ k(x, x) @ a + b @ k(y, y) @ b - 2 * a @ k(x, y) @ b
        cases.append({"x": x.tolist(), "wx": wx.tolist(), "y": y.tolist(), "wy": wy.tolist(),
                      "sigma": sigma, "wmmd2": float(v)})
    return cases


def ot_cases():
    cases = []
    for n, m, d in [(8, 8, 2), (64, 64, 8), (7, 5, 3), (12, 30, 4), (1, 6, 2), (50, 37, 2)]:
        x = rng.normal(0, 1, (n, d))
        y = rng.normal(0.3, 1.2, (m, d))
        a, b = np.full(n, 1 / n), np.full(m, 1 / m)
        m1 = ot.dist(x, y, metric="euclidean")
        m2 = ot.dist(x, y, metric="sqeuclidean")
        w1 = ot.emd2(a, b, m1, numItermax=10_000_000)
        w2 = np.sqrt(ot.emd2(a, b, m2, numItermax=10_000_000))
        cases.append({"x": x.tolist(), "y": y.tolist(), "w1": float(w1), "w2": float(w2)})
    return cases


def knn_kl(x, y, k):
    n, d = x.shape
    m = len(y)
    rho = cKDTree(x).query(x, k + 1)[0][:, k]
    nu = cKDTree(y).query(x, k)[0]
    nu = nu[:, k - 1] if k > 1 else nu
    return float(d / n * np.log(nu / rho).sum() + np.log(m / (n - 1)))


def knn_cases():
    cases = []
    for n, m, d, k in [(40, 50, 2, 1), (60, 45, 3, 3), (30, 30, 1, 2)]:
        x = rng.normal(0, 1, (n, d))
        y = rng.normal(0.5, 1.5, (m, d))
        cases.append({"x": x.tolist(), "y": y.tolist(), "k": k, "kl": knn_kl(x, y, k)})
    return cases


def inverse_alr(x):
    e = np.exp(x)
    s = 1 + e.sum(axis=1, keepdims=True)
    return np.hstack([e / s, 1 / s])


def dirichlet_max_loglik(y):
    logy = np.log(y)
    def nll(la):
        return -stats.dirichlet.logpdf(y.T, np.exp(la)).sum()
    def grad(la):
        a = np.exp(la)
        n = len(y)
        g = n * (special.digamma(a.sum()) - special.digamma(a)) + logy.sum(0)
        return -g * a
    res = optimize.minimize(nll, np.zeros(y.shape[1]), jac=grad, method="L-BFGS-B",
                            options={"gtol": 1e-13, "ftol": 1e-15, "maxiter": 10_000})
    return -res.fun


def dirichlet_cases():
    cases = []
    for n, d, shift_at, min_seg in [(24, 2, 12, 4), (30, 3, 20, 5)]:
        x = rng.normal(0, 0.5, (n, d))
        x[shift_at:] += 1.0
        y = inverse_alr(x)
        l_all = dirichlet_max_loglik(y)
        best, tau_best = -np.inf, None
        for tau in range(min_seg, n - min_seg + 1):
            z = dirichlet_max_loglik(y[:tau]) + dirichlet_max_loglik(y[tau:]) - l_all
            if z > best:
                best, tau_best = z, tau
        cases.append({"x": x.tolist(), "min_seg": min_seg, "statistic": float(best), "split": tau_best})
    return cases


def bocpd_reference():
    """Run-length posterior after each step, NumPy + scipy.stats.t."""
    T, d = 25, 2
    x = rng.normal(0, 1, (T, d))
    x[12:] += np.array([2.5, -1.5])
    mu0, kappa0, alpha0, beta0, lam = 0.0, 1.0, 1.0, 1.0, 20.0
    H = 1 / lam
    logR = np.array([0.0])
    mu = np.full((1, d), mu0); kappa = np.full((1, d), kappa0)
    alpha = np.full((1, d), alpha0); beta = np.full((1, d), beta0)
    posts, maps, means, variances = [], [], [], []
    for t in range(T):
        scale = np.sqrt(beta * (kappa + 1) / (alpha * kappa))
        logpred = stats.t.logpdf(x[t][None, :], 2 * alpha, loc=mu, scale=scale).sum(1)
        growth = logR + logpred + np.log(1 - H)
        cp = special.logsumexp(logR + logpred + np.log(H))
        new = np.concatenate([[cp], growth])
        new -= special.logsumexp(new)
        mu_n = (kappa * mu + x[t]) / (kappa + 1)
        beta_n = beta + kappa * (x[t] - mu) ** 2 / (2 * (kappa + 1))
        mu = np.vstack([np.full((1, d), mu0), mu_n])
        kappa = np.vstack([np.full((1, d), kappa0), kappa + 1])
        alpha = np.vstack([np.full((1, d), alpha0), alpha + 0.5])
        beta = np.vstack([np.full((1, d), beta0), beta_n])
        logR = new
        R = np.exp(logR)
        posts.append(R.tolist())
        maps.append(int(np.argmax(R)))
        nu = 2 * alpha
        s2 = beta * (kappa + 1) / (alpha * kappa)
        var = np.where(nu > 2, s2 * nu / np.maximum(nu - 2, 1e-300), s2)
        m = (R[:, None] * mu).sum(0)
        v = (R[:, None] * (var + mu ** 2)).sum(0) - m ** 2
        means.append(m.tolist()); variances.append(v.tolist())
    return {"x": x.tolist(), "prior": {"mu": mu0, "kappa": kappa0, "alpha": alpha0, "beta": beta0},
            "lambda": lam, "posteriors": posts, "map": maps, "pred_mean": means, "pred_var": variances}


def river_streams():
    streams = []
    r = random.Random(12345)
    s = r.choices([0, 1], k=1000) + r.choices(range(4, 8), k=1000)
    streams.append(("river-doc", [float(v) for v in s]))
    g = np.random.default_rng(7)
    streams.append(("gauss-shift", np.concatenate([g.normal(0, 1, 1500), g.normal(1.0, 1, 1500)]).tolist()))
    streams.append(("gauss-var", np.concatenate([g.normal(0, 1, 1000), g.normal(0, 3, 1000)]).tolist()))
    streams.append(("gauss-down", np.concatenate([g.normal(0, 1, 800), g.normal(-2.0, 1, 800), g.normal(1.0, 1, 800)]).tolist()))
    out = []
    for name, xs in streams:
        ph, ad = drift.PageHinkley(), drift.ADWIN()
        pa, aa = [], []
        for i, v in enumerate(xs):
            ph.update(v)
            ad.update(v)
            if ph.drift_detected:
                pa.append(i)
            if ad.drift_detected:
                aa.append(i)
        out.append({"name": name, "x": xs, "page_hinkley": pa, "adwin": aa})
    return out


def add_river_alarms():
    """Adds this river version's ADWIN and Page-Hinkley alarms to river_streams.json."""
    path = os.path.join(OUT, "river_streams.json")
    with open(path) as f:
        data = json.load(f)
    tag = river.__version__.replace(".", "_")
    for s in data["streams"]:
        ph, ad = drift.PageHinkley(), drift.ADWIN()
        pa, aa = [], []
        for i, v in enumerate(s["x"]):
            ph.update(v)
            ad.update(v)
            if ph.drift_detected:
                pa.append(i)
            if ad.drift_detected:
                aa.append(i)
        s["adwin_river_" + tag] = aa
        s["page_hinkley_river_" + tag] = pa
    data["versions"]["river_added"] = river.__version__
    with open(path, "w") as f:
        json.dump(data, f)
    print("added river", river.__version__, "alarms to", path)


def main():
    import sys
    if "--add-river-alarms" in sys.argv:
        add_river_alarms()
        return
    os.makedirs(OUT, exist_ok=True)
    versions = {"numpy": np.__version__, "scipy": scipy.__version__, "pot": ot.__version__,
                "river": river.__version__}
    ref = {"versions": versions, "welch": welch_cases(), "mmd": mmd_cases(), "wmmd": wmmd_cases(),
           "ot": ot_cases(), "knn_kl": knn_cases(), "dirichlet": dirichlet_cases(),
           "bocpd": bocpd_reference()}
    with open(os.path.join(OUT, "reference.json"), "w") as f:
        json.dump(ref, f)
    with open(os.path.join(OUT, "river_streams.json"), "w") as f:
        json.dump({"versions": versions, "streams": river_streams()}, f)
    print("wrote", OUT, versions)


if __name__ == "__main__":
    main()
