"""NMPC on the generated CasADi functions.

* ``task``       — the task (path, bucket raise, limits, weights) and its TOML scenarios
                   (ssmm/mpc/scenarios/*.toml);
* ``control_model`` — the control model around the generated ``control_dynamics`` /
                   ``wheel_loads`` (derive/control_model.py);
* ``ocp``        — the multiple-shooting OCP and its solvers (SQP + HPIPM, fatrop, IPOPT);
* ``controller`` — the MPC that runs it: warm starts, the condensed SQP (``condensed``), the
                   real-time iteration (``rti``), safe fallback; ``feasibility`` checks a task;
* ``compiled``   — the shooting step and its Jacobian code-generated and compiled once;
* ``plant``      — the full simulator (ssmm.sim) as the plant; the control model as a
                   check-only plant;
* ``run``        — the closed loop, log, summary; ``plots``; ``cli`` (``ssmm mpc``).

Python use::

    from ssmm.mpc.task import load_task
    from ssmm.mpc.run import run, write_outputs
    res = run(load_task("default"))            # against the full simulator (rim wheels)
    print(res.summary["tracking_rms_m"], res.summary["solve_ms_median"])
    write_outputs(res, "mpc_out")
"""
