import os

import numpy as np
import pytest

# the registry's large functions (the state Jacobian, the derivatives) at -O0 in the tests:
# they are called for their values, a few times each; -O1 compiles them several times slower
# (ssmm/backends/compile.py large_cflags, docs/derivation.md)
os.environ.setdefault("SSMM_LARGE_CFLAGS", "-O0")


def random_states(model, n, seed=0):
    """Random q, v, tau, fext, gravity batches in the generated-code conventions."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, model.nq))
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(-np.pi, np.pi, size=(n, model.nq - 7))
    v = rng.normal(size=(n, model.nv))
    tau = rng.normal(scale=500.0, size=(n, model.nv - 6))
    fext = rng.normal(scale=1000.0, size=(n, 6 * len(model.bodies)))
    g = np.tile(model.gravity, (n, 1))
    return q, v, tau, fext, g


@pytest.fixture(scope="session")
def cat():
    from derive.model import load_model
    return load_model()


# Tests that took 45 s or more in a fresh-clone run of the whole suite on this 2-core machine
# under load (~15 s or more on an idle one): most render or compile a model variant that
# the shared cache then holds for the others.  They carry the `slow` mark: `make test` and
# CI run everything, `pytest -m "not slow"` is the quick loop while editing.
SLOW = {
    "tests/test_cache.py::test_a_builder_killed_by_a_signal_leaves_no_entry",
    "tests/test_data_apply.py::test_apply_regenerates_and_closes_the_loop",
    "tests/test_data_apply.py::test_failed_regeneration_restores_the_model",
    "tests/test_data_apply.py::test_regenerated_code_carries_every_effect",
    "tests/test_data_identify.py::test_each_effect_is_found",
    "tests/test_data_identify.py::test_two_effects_at_once",
    "tests/test_planted_effect.py::test_the_planted_effect_is_identified_from_a_log_simulated_with_it",
    "tests/test_derivatives.py::test_c_derivatives_run_clean_under_sanitizers",
    "tests/test_emit.py::test_bucket_enabled_end_to_end",
    "tests/test_emit.py::test_c_compiles_strictly_and_runs_clean_under_sanitizers",
    "tests/test_emit.py::test_failed_regeneration_leaves_old_files",
    "tests/test_emit.py::test_generated_matches_sympy_graph",
    "tests/test_emit.py::test_output_is_deterministic_across_hash_seeds",
    "tests/test_engine_reference.py::test_every_function_equals_the_sympy_engines",
    "tests/test_fleet_identify.py::test_distributed_equals_single_bad_log_reported",
    "tests/test_fleet_identify.py::test_resume_after_killed_worker_and_killed_run",
    "tests/test_fleet_identify.py::test_serial_equals_distributed",
    "tests/test_fleet_sweep.py::test_a_model_parameter_monte_carlo_renders_one_variant",
    "tests/test_identify_any_machine.py::test_a_noise_free_log_of_any_machine_has_no_effect",
    "tests/test_identify_any_machine.py::test_identify_cli_on_another_machine",
    "tests/test_identify_any_machine.py::test_rolling_resistance_on_any_machine",
    "tests/test_identify_any_machine.py::test_viscous_friction_in_one_joint_is_found_in_that_joint",
    "tests/test_identify_honest.py::test_new_library_effects_are_named",
    "tests/test_mpc.py::test_closed_loop_on_the_32_point_plant",
    "tests/test_regenerate_other_models.py::test_regenerate_and_check_another_model_beside_its_file",
    "tests/test_mpc.py::test_mpc_on_another_model_file",
    "tests/test_mpc_machines.py::test_closed_loop_on_the_loader_against_the_full_simulator",
    "tests/test_mpc_machines.py::test_closed_loop_on_the_husky_ur5_against_the_full_simulator",
    "tests/test_mpc_machines.py::test_closed_loop_on_the_six_wheel_carrier_against_the_full_simulator",
    "tests/test_readme_on_husky.py::test_every_readme_command_on_the_husky_ur5",
    "tests/test_runtime_params.py::test_a_runtime_simulation_equals_the_baked_variant",
    "tests/test_runtime_params.py::test_generated_functions_follow_params_in_every_target",
    "tests/test_self_consistency.py::test_a_models_own_log_has_no_effect",
    "tests/test_sim_any_machine.py::test_the_cat_gains_on_a_husky_are_named",
    "tests/test_sim_api.py::test_drive_lag_states_are_integrated",
    "tests/test_sim_physics.py::test_rest_penetration_point_contact",
    "tests/test_sim_physics.py::test_sliding_turn_flutters_with_the_papers_damping",
    "tests/test_sim_physics.py::test_turn_in_place_chatter_is_the_papers_damping",
    "tests/test_sim_slip.py::test_paper_model_turn_time_average_against_a_finer_step",
}


# Tests that simulate the paper's 137-point model file (models/cat262c_paper.toml): its
# simulation variant takes ~30 s to render and ~17 s to compile on first use.  One xdist group
# (`--dist loadgroup`, pyproject.toml) runs them on one worker, so that the first renders it and
# the others find it in the shared cache, instead of two workers rendering it at once.
PAPER_VARIANT = ("tests/test_self_consistency.py::", "tests/test_sim_rhs.py::",
                 "tests/test_sim_physics.py::test_rest_penetration_point_contact",
                 "tests/test_mpc.py::test_closed_loop_on_the_32_point_plant",
                 "tests/test_sim_slip.py::test_paper_model_")
# Modules whose module-scoped fixture is expensive (a model variant, a paper-check derivation,
# simulated logs): one group each, so that the fixture runs on one worker, not on both.
# (test_data_apply.py also for its order: the last test reads what the --apply test wrote.)
# (test_sim_implicit.py: its two tests of run-time parameters render one implicit-step variant;
# test_identify_honest.py: tests that read the same log share its identification.)
MODULE_GROUPS = ("tests/test_paper_check.py", "tests/test_report_html.py", "tests/test_transactions.py",
                 "tests/test_runtime_params.py", "tests/test_fleet_identify.py", "tests/test_data_apply.py",
                 "tests/test_sim_implicit.py", "tests/test_identify_honest.py")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid.split("[")[0] in SLOW:
            item.add_marker(pytest.mark.slow)
        if item.nodeid.startswith(PAPER_VARIANT):
            item.add_marker(pytest.mark.xdist_group("paper_variant"))
        elif item.nodeid.split("::")[0] in MODULE_GROUPS:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
