"""Zhai's explicit two-step integration of the coupled equations (Zhai, IJNME 39, 1996).

    X_{n+1} = X_n + V_n h + (1/2 + psi) A_n h^2 - psi A_{n-1} h^2
    V_{n+1} = V_n + (1 + phi) A_n h - phi A_{n-1} h
    A_{n+1} = M^-1 F(X_{n+1}, V_{n+1}, t_{n+1})

with psi = phi = 1/2, and psi = phi = 0 on the first step. Stable for h * omega_max < 2.

The force evaluation is written out for the modal vehicle–slab-track model (all track modes
are mass-normalised, so M is the identity there) and for a whole batch of damage vectors at
once: the state is stored DOF-major (n_dof x batch), so the four large modal couplings are
matrix products over the whole batch, done by BLAS; everything else is a loop over
contiguous memory. No allocation happens inside the time-step loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N_VEHICLE = 10


@njit(cache=True, fastmath=True, nogil=True)
def _matmul(a, b, out):  # pragma: no cover - compiled
    """out = a @ b without allocation; a single column goes to BLAS gemv, not gemm."""
    if b.shape[1] == 1:
        np.dot(a, b.reshape(b.shape[0]), out.reshape(out.shape[0]))
    else:
        np.dot(a, b, out)


@njit(cache=True, fastmath=True, nogil=True)
def accelerations(
    X, V, A, contact, step, keep,
    wheel_x, irregularity,
    vehicle_mass, vehicle_k, vehicle_c, vehicle_gravity,
    rail_omega2, rail_scale, rail_wavenumber, pad_rail_shapes, pad_rail_shapes_t, pad_k, pad_c,
    pad_slab, pad_slab_shapes, slab_omega2, n_slab_modes,
    ca_slab, ca_slab_shapes, ca_k, ca_c, support_omega2, support_damping,
    support_shapes, support_shapes_t, hertz_g,
    sin_table, work_rail, work_pad, work_support, work_ca, slab_pad, slab_ca,
):  # pragma: no cover - compiled
    """Fill A and contact from X, V at time step ``step``.

    Layout: DOF-major, batch-minor. X, V, A are (n_dof x batch), contact (4 x batch), keep
    (CA points x batch). The four large couplings (rail modes <-> pads, support modes <-> mortar
    points) are matrix products over the whole batch (BLAS); the work arrays are scratch:
    work_rail (rail modes x batch), work_pad (pads x batch), work_support (support modes x
    batch), work_ca (CA points x batch), slab_pad and slab_ca (slab modes x batch).
    """
    n_batch = X.shape[1]
    n_rail = rail_omega2.shape[0]
    n_support = support_omega2.shape[0]
    n_pads = pad_rail_shapes.shape[0]
    n_ca = support_shapes.shape[0]
    n_slabs_modes = X.shape[0] - N_VEHICLE - n_rail - n_support
    i_rail = N_VEHICLE
    i_slab = N_VEHICLE + n_rail
    i_support = i_slab + n_slabs_modes
    q_rail = X[i_rail:i_slab]
    v_rail = V[i_rail:i_slab]
    a_rail = A[i_rail:i_slab]
    q_slab = X[i_slab:i_support]
    v_slab = V[i_slab:i_support]
    a_slab = A[i_slab:i_support]
    q_sup = X[i_support:]
    v_sup = V[i_support:]
    a_sup = A[i_support:]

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

    # Hertz contact, loss of contact allowed.
    for j in range(4):
        for b in range(n_batch):
            w_rail = 0.0
            for k in range(n_rail):
                w_rail += sin_table[j, k] * q_rail[k, b]
            dz = X[6 + j, b] - w_rail - irregularity[step, j]
            contact[j, b] = (dz / hertz_g) ** 1.5 if dz > 0.0 else 0.0

    # Vehicle: gravity, suspension, two wheel loads per wheelset.
    for i in range(N_VEHICLE):
        for b in range(n_batch):
            f = vehicle_gravity[i]
            for m in range(N_VEHICLE):
                f -= vehicle_k[i, m] * X[m, b] + vehicle_c[i, m] * V[m, b]
            if i >= 6:
                f -= 2.0 * contact[i - 6, b]
            A[i, b] = f / vehicle_mass[i]

    # Free modal terms, and the wheel loads on the rail.
    for k in range(n_rail):
        w2 = rail_omega2[k]
        for b in range(n_batch):
            f = -w2 * q_rail[k, b]
            for j in range(4):
                f += contact[j, b] * sin_table[j, k]
            a_rail[k, b] = f
            work_rail[k, b] = pad_k * q_rail[k, b] + pad_c * v_rail[k, b]
    for q in range(n_slabs_modes):
        w2 = slab_omega2[q % n_slab_modes]
        for b in range(n_batch):
            a_slab[q, b] = -w2 * q_slab[q, b]
            slab_pad[q, b] = pad_k * q_slab[q, b] + pad_c * v_slab[q, b]
            slab_ca[q, b] = ca_k * q_slab[q, b] + ca_c * v_slab[q, b]
    for k in range(n_support):
        w2 = support_omega2[k]
        dk = support_damping[k]
        for b in range(n_batch):
            a_sup[k, b] = -w2 * q_sup[k, b] - dk * v_sup[k, b]
            work_support[k, b] = ca_k * q_sup[k, b] + ca_c * v_sup[k, b]

    # Rail pads: compression force F = k (w_rail - w_slab) + c (v_rail - v_slab).
    _matmul(pad_rail_shapes, work_rail, work_pad)
    # The slab side of each pad; short loops over the slab modes go innermost for a single
    # member, the batch innermost otherwise (contiguous either way).
    if n_batch == 1:
        for i in range(n_pads):
            s0 = pad_slab[i] * n_slab_modes
            f = work_pad[i, 0]
            for m in range(n_slab_modes):
                f -= pad_slab_shapes[i, m] * slab_pad[s0 + m, 0]
            work_pad[i, 0] = f
            for m in range(n_slab_modes):
                a_slab[s0 + m, 0] += pad_slab_shapes[i, m] * f
    else:
        for i in range(n_pads):
            s0 = pad_slab[i] * n_slab_modes
            row = work_pad[i]
            for m in range(n_slab_modes):
                phi = pad_slab_shapes[i, m]
                zs = slab_pad[s0 + m]
                for b in range(n_batch):
                    row[b] -= phi * zs[b]
            for m in range(n_slab_modes):
                phi = pad_slab_shapes[i, m]
                acc = a_slab[s0 + m]
                for b in range(n_batch):
                    acc[b] += phi * row[b]
    _matmul(pad_rail_shapes_t, work_pad, work_rail)
    for k in range(n_rail):
        for b in range(n_batch):
            a_rail[k, b] -= work_rail[k, b]

    # CA mortar: compression force (1 - d) [k (w_slab - w_support) + c (...)] per point.
    _matmul(support_shapes, work_support, work_ca)
    if n_batch == 1:
        for c in range(n_ca):
            s0 = ca_slab[c] * n_slab_modes
            f = -work_ca[c, 0]
            for m in range(n_slab_modes):
                f += ca_slab_shapes[c, m] * slab_ca[s0 + m, 0]
            f *= keep[c, 0]
            work_ca[c, 0] = f
            for m in range(n_slab_modes):
                a_slab[s0 + m, 0] -= f * ca_slab_shapes[c, m]
    else:
        for c in range(n_ca):
            s0 = ca_slab[c] * n_slab_modes
            row = work_ca[c]
            kept = keep[c]
            for b in range(n_batch):
                row[b] = -row[b]
            for m in range(n_slab_modes):
                phi = ca_slab_shapes[c, m]
                zs = slab_ca[s0 + m]
                for b in range(n_batch):
                    row[b] += phi * zs[b]
            for b in range(n_batch):
                row[b] *= kept[b]
            for m in range(n_slab_modes):
                phi = ca_slab_shapes[c, m]
                acc = a_slab[s0 + m]
                for b in range(n_batch):
                    acc[b] -= phi * row[b]
    _matmul(support_shapes_t, work_ca, work_support)
    for k in range(n_support):
        for b in range(n_batch):
            a_sup[k, b] += work_support[k, b]


@njit(cache=True, fastmath=True, nogil=True)
def zhai_run(
    X, V, A, A_prev, contact, first_step, step0, n_steps, h, psi, phi,
    record_every, out_wheel_acc, out_contact, out_vehicle, keep,
    wheel_x, irregularity,
    vehicle_mass, vehicle_k, vehicle_c, vehicle_gravity,
    rail_omega2, rail_scale, rail_wavenumber, pad_rail_shapes, pad_rail_shapes_t, pad_k, pad_c,
    pad_slab, pad_slab_shapes, slab_omega2, n_slab_modes,
    ca_slab, ca_slab_shapes, ca_k, ca_c, support_omega2, support_damping,
    support_shapes, support_shapes_t, hertz_g,
    sin_table, work_rail, work_pad, work_support, work_ca, slab_pad, slab_ca,
):  # pragma: no cover - compiled
    """Advance the batch state (X, V, A, A_prev; n_dof x batch) by n_steps from step0.

    At every global step index that is a multiple of ``record_every`` the front-wheel
    acceleration, the four contact forces and the vehicle displacements are written to
    out_wheel_acc[r, :], out_contact[r, :, :] and out_vehicle[r, :, :] (r = 0, 1, ...).
    Returns the first-step flag to keep with the state.
    """
    n_dof, n_batch = X.shape
    h2 = h * h
    r = 0
    for n in range(n_steps):
        if first_step:
            ps, ph = 0.0, 0.0
        else:
            ps, ph = psi, phi
        c_a = (0.5 + ps) * h2
        c_ap = ps * h2
        d_a = (1.0 + ph) * h
        d_ap = ph * h
        for i in range(n_dof):
            for b in range(n_batch):
                ai = A[i, b]
                X[i, b] += V[i, b] * h + c_a * ai - c_ap * A_prev[i, b]
                V[i, b] += d_a * ai - d_ap * A_prev[i, b]
                A_prev[i, b] = ai
        first_step = False
        step = step0 + n + 1
        accelerations(
            X, V, A, contact, step, keep, wheel_x, irregularity,
            vehicle_mass, vehicle_k, vehicle_c, vehicle_gravity,
            rail_omega2, rail_scale, rail_wavenumber, pad_rail_shapes, pad_rail_shapes_t,
            pad_k, pad_c, pad_slab, pad_slab_shapes, slab_omega2, n_slab_modes,
            ca_slab, ca_slab_shapes, ca_k, ca_c, support_omega2, support_damping,
            support_shapes, support_shapes_t, hertz_g,
            sin_table, work_rail, work_pad, work_support, work_ca, slab_pad, slab_ca,
        )
        if step % record_every == 0:
            for b in range(n_batch):
                out_wheel_acc[r, b] = A[6, b]
                for j in range(4):
                    out_contact[r, b, j] = contact[j, b]
                for i in range(N_VEHICLE):
                    out_vehicle[r, b, i] = X[i, b]
            r += 1
    return first_step
