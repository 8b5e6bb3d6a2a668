#!/usr/bin/env python3
"""Fit the coefficients of shearguard's vectorisable tanh (crates/learning/src/learn/nn.rs, `tanh_rational`).

tanh x ~ x * P(x^2) / Q(x^2), P and Q of degree 4 in s = x^2, P(0) = Q(0) = 1, on |x| <= 9.1
(beyond, f32 tanh rounds to +-1). The relative error of P/Q against f(s) = tanh(sqrt s)/sqrt s
is minimised in the minimax sense by Loeb's linearisation (weights 1/(f Q_prev)) with Lawson's
multiplicative reweighting, in f64; the coefficients are then rounded to f32 and the error of
the f32 evaluation (Horner, no FMA, as in Rust) is measured against numpy's f64 tanh on every
7th positive f32 bit pattern. Needs only numpy: `.venv/bin/python scripts/fit-tanh.py`.
"""
import numpy as np

CLAMP = 9.1
DEG = 4


def fit(iters=2000):
    x = np.concatenate([np.linspace(0.0, CLAMP, 20000)[1:], np.geomspace(1e-4, CLAMP, 5000)])
    x.sort()
    s, f = x * x, np.tanh(x) / x
    w, q_prev = np.ones_like(s), np.ones_like(s)
    vs = np.vander(s, DEG + 1, increasing=True)
    for _ in range(iters):
        a = np.hstack([vs, -f[:, None] * vs[:, 1:]])
        scale = np.sqrt(w) / (f * q_prev)
        sol, *_ = np.linalg.lstsq(a * scale[:, None], f * scale, rcond=None)
        p, q = sol[: DEG + 1], np.concatenate([[1.0], sol[DEG + 1 :]])
        q_prev = vs @ q
        err = np.abs(vs @ p / q_prev - f) / f
        w = w * err
        w /= w.sum()
    return p, q, err.max()


def eval_f32(x, p32, q32):
    x = np.clip(x.astype(np.float32), np.float32(-CLAMP), np.float32(CLAMP))
    s = x * x
    num, den = p32[DEG], q32[DEG]
    for k in range(DEG - 1, -1, -1):
        num = num * s + p32[k]
        den = den * s + q32[k]
    return np.clip((x * num) / den, np.float32(-1.0), np.float32(1.0))


def main():
    p, q, e = fit()
    p32, q32 = p.astype(np.float32), q.astype(np.float32)
    print(f"f64 fit: max relative error {e:.3e}")
    print("P =", [repr(np.float32(v)).replace("np.float32(", "").rstrip(")") for v in p32])
    print("Q =", [repr(np.float32(v)).replace("np.float32(", "").rstrip(")") for v in q32])
    x = np.arange(0, 0x7F800000, 7, dtype=np.uint32).view(np.float32)
    y = eval_f32(x, p32, q32)
    t = np.tanh(x.astype(np.float64))
    ae = np.abs(y.astype(np.float64) - t)
    pos = t > 0
    re = ae[pos] / t[pos]
    ulp = np.abs(y.view(np.int32).astype(np.int64) - t.astype(np.float32).view(np.int32).astype(np.int64))
    print(f"f32 evaluation: max abs {ae.max():.3e}, max rel {re.max():.3e} (at x = {x[pos][re.argmax()]}),"
          f" max {ulp.max()} ulp, mean {ulp.mean():.2f} ulp")


if __name__ == "__main__":
    main()
