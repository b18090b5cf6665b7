"""Where a physics step's time goes: MuJoCo Warp's stages, each captured and timed on its own.

:func:`physics_stage_profile` replays the stages of one ``mujoco_warp.step`` (as
``mujoco_warp.forward`` then the Euler integrator run them, through mujoco_warp's public
functions) one by one, each captured as its own Warp graph, and times every stage over many
replays on the simulator's own model and data. The stages' sum is reported beside a captured
whole step, so the split can be checked against the real thing. ``warpcatch bench sim
--profile`` prints it.
"""

from __future__ import annotations

import time

import warp as wp


def _stages(mjw, m, d) -> list[tuple[str, callable]]:
    return [
        ("kinematics", lambda: mjw.fwd_kinematics(m, d)),  # kinematics, com_pos, (camlight, tendon)
        ("inertia", lambda: mjw.crb(m, d)),  # composite rigid bodies: M
        ("collision", lambda: mjw.collision(m, d)),  # broadphase + narrowphase
        ("constraint", lambda: mjw.make_constraint(m, d)),  # contact and limit rows
        ("transmission", lambda: mjw.transmission(m, d)),
        ("velocity", lambda: mjw.fwd_velocity(m, d)),  # com_vel, passive forces, rne (bias)
        ("actuation", lambda: mjw.fwd_actuation(m, d)),
        ("acceleration", lambda: mjw.fwd_acceleration(m, d, factorize=True)),  # factor M, qacc_smooth
        ("solver", lambda: mjw.solve(m, d)),  # the constraint solver
        ("integration", lambda: mjw.euler(m, d)),
    ]


def physics_stage_profile(sim, reps: int = 50) -> dict:
    """ms per physics step of every stage (and of a captured whole step) for ``sim``'s worlds.

    The worlds' state advances while the stages replay (each replay is a real step), so the
    figures are taken on moving arms and flying objects, as in the task.
    """
    import mujoco_warp as mjw

    m, d = sim.m, sim.d
    with wp.ScopedDevice(sim.device):
        graphs = []
        for name, fn in _stages(mjw, m, d):
            with wp.ScopedCapture() as cap:
                fn()
            graphs.append((name, cap.graph))
        with wp.ScopedCapture() as cap:
            mjw.step(m, d)
        whole = cap.graph
        spent = {name: 0.0 for name, _ in graphs}
        for _ in range(3):  # warm
            for _, g in graphs:
                wp.capture_launch(g)
        wp.synchronize_device(sim.device)
        for _ in range(reps):
            for name, g in graphs:
                t0 = time.perf_counter()
                wp.capture_launch(g)
                wp.synchronize_device(sim.device)
                spent[name] += time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(reps):
            wp.capture_launch(whole)
        wp.synchronize_device(sim.device)
        step_ms = (time.perf_counter() - t0) / reps * 1e3
    stages = {k: v / reps * 1e3 for k, v in spent.items()}
    total = sum(stages.values())
    return {"nworld": sim.nworld, "reps": reps, "ms_per_physics_step": step_ms, "stages_ms": stages,
            "stages_sum_ms": total, "stages_share": {k: v / total for k, v in stages.items()}}
