"""Baseline for BENCHMARKS.md: the 10 s `slalom` closed loop of `tuner sim` in plain
Python/numpy (the same model, ZOH + RK4 in 4 substeps, law `sc`, online ISE/IAE metrics).

Run: python3 tuner/benches/closed_loop_numpy.py [repeats]   (needs `pip install numpy`)
Prints the median wall time of one 10 s simulation and the final errors, so the Rust figure
(`cargo bench -p tuner-core --bench closed_loop`) can be put as a ratio against it in one sitting.
"""
import sys
import time

import numpy as np

I_THETA, I_W, MASS, D, A = 1.35, 5e-3, 25.0, 0.2, 0.1
H, N, SUBSTEPS = 1e-3, 10_000, 4
K = np.array([455.0, 497.0])
T = np.array([0.004, 0.003])


def matrices(psi, psi_dot):
    tan, sin, sec2 = np.tan(psi), np.sin(psi), 1.0 / np.cos(psi) ** 2
    m = np.array([[MASS + I_THETA * tan**2 / D**2 + 8 * I_W / A**2, 2 * I_W * tan / D],
                  [2 * I_W * tan / D, 2 * I_W]])
    vm = np.array([[I_THETA * tan * sec2 * psi_dot / D**2, 0.0],
                   [2 * I_W * sec2 * psi_dot / D, 0.0]])
    n = np.diag([1 + 1 / A + sin**2, 1.0])
    return m, vm, n


def derivative(s, tau):
    x, y, theta, psi, phi, v, psi_dot = s
    m, vm, n = matrices(psi, psi_dot)
    vel = np.array([v, psi_dot])
    acc = np.linalg.solve(m, n @ tau - vm @ vel)
    return np.array([v * np.cos(theta), v * np.sin(theta), v * np.tan(psi) / D, psi_dot, v / A,
                     acc[0], acc[1]])


def simulate():
    s = np.zeros(7)
    integral = np.zeros(2)
    ise = iae = 0.0
    hs = H / SUBSTEPS
    for k in range(N):
        t = k * H
        v_d = np.array([1.0, np.cos(2 * t)])
        v_d_dot = np.array([0.0, -2 * np.sin(2 * t)])
        vel = s[5:7]
        e = v_d - vel
        sigma = K * e + integral
        m, vm, n = matrices(s[3], s[6])
        accel = e / K + sigma / (K * T) + v_d_dot
        tau = np.linalg.solve(n, m @ accel + vm @ vel)  # eq. 27
        integral = integral + H * e
        ise += H * float(e @ e)
        iae += H * float(np.abs(e).sum())
        for _ in range(SUBSTEPS):
            k1 = derivative(s, tau)
            k2 = derivative(s + 0.5 * hs * k1, tau)
            k3 = derivative(s + 0.5 * hs * k2, tau)
            k4 = derivative(s + hs * k3, tau)
            s = s + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s, ise, iae


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        s, ise, iae = simulate()
        times.append(time.perf_counter() - start)
    times.sort()
    print(f"numpy closed loop, 10 s slalom: median {times[len(times) // 2] * 1e3:.0f} ms "
          f"over {repeats} runs (final v = {s[5]:.6f}, psi_dot = {s[6]:.6f}, ISE = {ise:.6g}, IAE = {iae:.6g})")


if __name__ == "__main__":
    main()
