"""Kinematics benchmark: single FK + Jacobian (µs) and batched FK throughput.

Targets (issue 2, 7-DOF arm, 2 cores): single FK + 6×7 Jacobian ≤ 30 µs median; batched FK of
B = 10,000 configurations ≥ 1,000,000 configurations/s.

``chain_*`` columns: the solvers' serial chain (:mod:`ikcore.kinematics.chain`, the compiled
kernel) — pose + Jacobian of one site for one configuration (a Python call of the kernel) and for
B = 10,000 configurations in one call.
"""

from __future__ import annotations

import numpy as np

from .. import forward_kinematics, presets, site_jacobian, site_pose_jacobian
from ..kinematics.chain import serial_chain
from . import time_call


def run(quick: bool = False) -> list[dict]:
    """Measure every model; returns one row per model."""
    rng = np.random.default_rng(0)
    rows = []
    models = [presets.panda(), presets.planar_chain(100), presets.humanoid()]
    for model in models:
        q = model.random_q(rng)
        site = 0

        def single(model=model, q=q, site=site) -> object:
            return site_jacobian(model, forward_kinematics(model, q), site)

        def lean(model=model, q=q, site=site) -> object:
            return site_pose_jacobian(model, q, site)

        def fk_only(model=model, q=q) -> object:
            return forward_kinematics(model, q)

        t_single = time_call(single, repeat=200 if quick else 2000)
        t_fk = time_call(fk_only, repeat=200 if quick else 2000)
        t_lean = time_call(lean, repeat=200 if quick else 2000)
        B = 10_000
        Q = model.random_q(rng, B)
        t_batch = time_call(
            lambda model=model, Q=Q: forward_kinematics(model, Q), repeat=3 if quick else 10, warmup=1
        )
        chain = serial_chain(model, site)
        code_one = code_batch = float("nan")
        if chain is not None:
            Q1 = [q[None] + 1e-9 * k for k in range(2)]  # (alternating: past the one-entry cache)
            state = {"k": 0}

            def one(chain=chain, Q1=Q1, state=state) -> object:
                state["k"] ^= 1
                return chain.evaluate(Q1[state["k"]])

            code_one = float(np.median(time_call(one, repeat=2000)) * 1e6)
            code_batch = float(np.median(time_call(lambda c=chain, Q=Q: c.evaluate(Q), repeat=10, warmup=1)))
        rows.append(
            {
                "model": model.name,
                "nq": model.nq,
                "fk_us_median": float(np.median(t_fk) * 1e6),
                "fk_jac_us_median": float(np.median(t_single) * 1e6),
                "fk_jac_us_p95": float(np.percentile(t_single, 95) * 1e6),
                "site_pose_jac_us_median": float(np.median(t_lean) * 1e6),
                "batch_B": B,
                "batch_fk_ms": float(np.median(t_batch) * 1e3),
                "batch_configs_per_s": float(B / np.median(t_batch)),
                "chain_pose_jac_us": code_one,
                "chain_batch_pose_jac_per_s": float(B / code_batch) if chain is not None else float("nan"),
            }
        )
    return rows
