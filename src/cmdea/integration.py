"""Zhai's explicit two-step integration of the coupled equations (Zhai, IJNME 39, 1996).

    X_{n+1} = X_n + V_n h + (1/2 + psi) A_n h^2 - psi A_{n-1} h^2
    V_{n+1} = V_n + (1 + phi) A_n h - phi A_{n-1} h
    A_{n+1} = M^-1 F(X_{n+1}, V_{n+1}, t_{n+1})

with psi = phi = 1/2, and psi = phi = 0 on the first step. Stable for h * omega_max < 2.

The force evaluation is written out for the modal vehicle–slab-track model (all track modes
are mass-normalised, so M is the identity there) and for a whole batch of damage vectors at
once: every loop over a large coupling matrix walks its rows once and applies each row to all
batch members while it is in cache. No allocation happens inside the time-step loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N_VEHICLE = 10


@njit(cache=True, fastmath=True, nogil=True)
def accelerations(
    X, V, A, contact, step, keep,
    wheel_x, irregularity,
    vehicle_mass, vehicle_k, vehicle_c, vehicle_gravity,
    rail_omega2, rail_scale, rail_wavenumber, pad_rail_shapes, pad_k, pad_c,
    pad_slab, pad_slab_shapes, slab_omega2, n_slab_modes,
    ca_slab, ca_slab_shapes, ca_k, ca_c, support_omega2, support_damping, ca_support_shapes,
    hertz_g, sin_table, work_rail, work_support,
):  # pragma: no cover - compiled
    """Fill A (batch x n_dof) and contact (batch x 4) from X, V at time step ``step``."""
    n_batch = X.shape[0]
    n_rail = rail_omega2.shape[0]
    n_support = support_omega2.shape[0]
    n_slabs_modes = (X.shape[1] - N_VEHICLE - n_rail - n_support)
    i_rail = N_VEHICLE
    i_slab = N_VEHICLE + n_rail
    i_support = i_slab + n_slabs_modes

    # Rail mode shapes at the four wheels: sin(k theta) by the Chebyshev recurrence.
    for j in range(4):
        theta = rail_wavenumber * wheel_x[step, j]
        two_cos = 2.0 * math.cos(theta)
        s_prev = 0.0
        s_curr = math.sin(theta)
        for k in range(n_rail):
            sin_table[j, k] = rail_scale * s_curr
            s_next = two_cos * s_curr - s_prev
            s_prev = s_curr
            s_curr = s_next

    for b in range(n_batch):
        # Hertz contact, loss of contact allowed.
        for j in range(4):
            w_rail = 0.0
            for k in range(n_rail):
                w_rail += sin_table[j, k] * X[b, i_rail + k]
            dz = X[b, 6 + j] - w_rail - irregularity[step, j]
            contact[b, j] = (dz / hertz_g) ** 1.5 if dz > 0.0 else 0.0
        # Vehicle: gravity, suspension, two wheel loads per wheelset.
        for i in range(N_VEHICLE):
            f = vehicle_gravity[i]
            for m in range(N_VEHICLE):
                f -= vehicle_k[i, m] * X[b, m] + vehicle_c[i, m] * V[b, m]
            if i >= 6:
                f -= 2.0 * contact[b, i - 6]
            A[b, i] = f / vehicle_mass[i]
        # Free modal terms and the wheel loads on the rail.
        for k in range(n_rail):
            f = -rail_omega2[k] * X[b, i_rail + k]
            for j in range(4):
                f += contact[b, j] * sin_table[j, k]
            A[b, i_rail + k] = f
            work_rail[b, k] = pad_k * X[b, i_rail + k] + pad_c * V[b, i_rail + k]
        for q in range(n_slabs_modes):
            A[b, i_slab + q] = -slab_omega2[q % n_slab_modes] * X[b, i_slab + q]
        for k in range(n_support):
            A[b, i_support + k] = (
                -support_omega2[k] * X[b, i_support + k] - support_damping[k] * V[b, i_support + k]
            )
            work_support[b, k] = ca_k * X[b, i_support + k] + ca_c * V[b, i_support + k]

    # Rail pads: compression force F = k (w_rail - w_slab) + c (v_rail - v_slab).
    for i in range(pad_rail_shapes.shape[0]):
        s0 = i_slab + pad_slab[i] * n_slab_modes
        for b in range(n_batch):
            f = 0.0
            for k in range(n_rail):
                f += pad_rail_shapes[i, k] * work_rail[b, k]
            for m in range(n_slab_modes):
                f -= pad_slab_shapes[i, m] * (pad_k * X[b, s0 + m] + pad_c * V[b, s0 + m])
            for k in range(n_rail):
                A[b, i_rail + k] -= f * pad_rail_shapes[i, k]
            for m in range(n_slab_modes):
                A[b, s0 + m] += f * pad_slab_shapes[i, m]

    # CA mortar points: compression force (1 - d) [k (w_slab - w_support) + c (...)].
    for c in range(ca_support_shapes.shape[0]):
        s0 = i_slab + ca_slab[c] * n_slab_modes
        for b in range(n_batch):
            kept = keep[b, c]
            if kept == 0.0:
                continue
            f = 0.0
            for m in range(n_slab_modes):
                f += ca_slab_shapes[c, m] * (ca_k * X[b, s0 + m] + ca_c * V[b, s0 + m])
            for k in range(n_support):
                f -= ca_support_shapes[c, k] * work_support[b, k]
            f *= kept
            for m in range(n_slab_modes):
                A[b, s0 + m] -= f * ca_slab_shapes[c, m]
            for k in range(n_support):
                A[b, i_support + k] += f * ca_support_shapes[c, k]


@njit(cache=True, fastmath=True, nogil=True)
def zhai_run(
    X, V, A, A_prev, contact, first_step, step0, n_steps, h, psi, phi,
    record_every, out_wheel_acc, out_contact, keep,
    wheel_x, irregularity,
    vehicle_mass, vehicle_k, vehicle_c, vehicle_gravity,
    rail_omega2, rail_scale, rail_wavenumber, pad_rail_shapes, pad_k, pad_c,
    pad_slab, pad_slab_shapes, slab_omega2, n_slab_modes,
    ca_slab, ca_slab_shapes, ca_k, ca_c, support_omega2, support_damping, ca_support_shapes,
    hertz_g, sin_table, work_rail, work_support,
):  # pragma: no cover - compiled
    """Advance the batch state (X, V, A, A_prev) by n_steps from time step step0.

    Every ``record_every`` steps the front-wheel acceleration and the four contact forces are
    written to out_wheel_acc[:, r] and out_contact[:, r, :], r counting from 0 for the first
    recorded step after step0. Returns True if the first step is still to come (never after a
    run of at least one step); the caller keeps it with the state.
    """
    n_batch, n_dof = X.shape
    h2 = h * h
    r = 0
    for n in range(n_steps):
        if first_step:
            ps, ph = 0.0, 0.0
        else:
            ps, ph = psi, phi
        for b in range(n_batch):
            for i in range(n_dof):
                a = A[b, i]
                ap = A_prev[b, i]
                X[b, i] += V[b, i] * h + (0.5 + ps) * a * h2 - ps * ap * h2
                V[b, i] += (1.0 + ph) * a * h - ph * ap * h
                A_prev[b, i] = a
        first_step = False
        step = step0 + n + 1
        accelerations(
            X, V, A, contact, step, keep, wheel_x, irregularity,
            vehicle_mass, vehicle_k, vehicle_c, vehicle_gravity,
            rail_omega2, rail_scale, rail_wavenumber, pad_rail_shapes, pad_k, pad_c,
            pad_slab, pad_slab_shapes, slab_omega2, n_slab_modes,
            ca_slab, ca_slab_shapes, ca_k, ca_c, support_omega2, support_damping,
            ca_support_shapes, hertz_g, sin_table, work_rail, work_support,
        )
        if step % record_every == 0:
            for b in range(n_batch):
                out_wheel_acc[b, r] = A[b, 6]
                for j in range(4):
                    out_contact[b, r, j] = contact[b, j]
            r += 1
    return first_step
