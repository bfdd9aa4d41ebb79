"""The ``slow`` marker: the tests that took 8 s or more each in a cold run on 2 workers (their
sum was about two thirds of the suite's CPU time). CI runs every test; the quick local command
leaves these out: ``python -m pytest -q -n 2 -m "not slow"``."""

from __future__ import annotations

import pytest

#: Node ids measured at >= 8 s (``pytest --durations``, cold kernel cache, 2 workers).
SLOW = frozenset(
    {
        "tests/test_ekf.py::test_two_tanks_default_does_not_diverge",
        "tests/test_units_invariance.py::test_balanced_lmi_designs_map_back_to_the_same_gains[fafe]",
        "tests/test_units_invariance.py::test_balanced_lmi_designs_map_back_to_the_same_gains[pi]",
        "tests/test_units_invariance.py::test_balanced_lmi_designs_map_back_to_the_same_gains[smo-eoi]",
        "tests/test_affine_model.py::test_an_observer_on_an_exact_affine_model_started_on_the_state_stays_on_it[s1-local]",
        "tests/test_affine_model.py::test_an_observer_on_an_exact_affine_model_started_on_the_state_stays_on_it[uio]",
        "tests/test_affine_model.py::test_strategy_2_ts_form_needs_the_affine_terms",
        "tests/test_backoff.py::test_pi_backs_off_instead_of_failing",
        "tests/test_batch.py::test_batch_simulate_equals_simulate",
        "tests/test_batch.py::test_parameter_draws_respecialise_per_run_only",
        "tests/test_bench.py::test_the_cli_writes_the_leaderboard_files_with_the_columns",
        "tests/test_bench_detection.py::test_rows_carry_the_detection_columns",
        "tests/test_cli.py::test_reproduce_selected_cases",
        "tests/test_config.py::test_run_config_writes_metrics_and_trajectory",
        "tests/test_config.py::test_the_non_paper_plant_estimates_its_fault[s1]",
        "tests/test_config.py::test_the_schema_in_the_examples_readme_is_a_valid_file",
        "tests/test_config.py::test_toml_and_builtin_routes_agree[paper_example1_s1.toml-ex1-constant-s1]",
        "tests/test_config.py::test_toml_and_builtin_routes_agree[paper_example1_s2.toml-ex1-constant-s2]",
        "tests/test_config.py::test_toml_and_builtin_routes_agree[paper_example2_s2.toml-ex2-s2-paper-gains]",
        "tests/test_contract.py::test_every_registered_kind_passes_the_contract[ekf]",
        "tests/test_contract.py::test_every_registered_kind_passes_the_contract[fafe]",
        "tests/test_contract.py::test_every_registered_kind_passes_the_contract[s1]",
        "tests/test_contract.py::test_every_registered_kind_passes_the_contract[s2-ts]",
        "tests/test_contract.py::test_every_registered_kind_passes_the_contract[s2]",
        "tests/test_contract.py::test_every_registered_kind_passes_the_contract[uio]",
        "tests/test_dask_backend.py::test_bench_on_a_cluster_gives_the_local_leaderboard",
        "tests/test_design_advice.py::test_design_prints_decay_and_the_hint_only_when_it_applies",
        "tests/test_ekf.py::test_continuous_discrete_filter_on_recorded_data_and_online",
        "tests/test_ekf.py::test_runs_from_toml_on_the_robot",
        "tests/test_estimate.py::test_online_steps_match_the_batch_estimate[euler]",
        "tests/test_figures.py::test_run_plot_and_plot_dir_write_figures_of_the_declared_channels",
        "tests/test_ftc.py::test_alarm_latches_after_the_hold_time_on_the_recorded_estimate",
        "tests/test_ftc.py::test_ftc_from_toml_and_the_cli",
        "tests/test_inverse_outputs.py::test_chosen_outputs_give_the_square_system_built_by_hand",
        "tests/test_kernel_cache.py::test_two_processes_that_need_one_kernel_at_once_compile_it_once",
        "tests/test_lanes.py::test_lanes_give_each_run_its_result_alone_to_the_bit",
        "tests/test_lanes.py::test_monte_carlo_rows_are_the_same_with_lanes",
        "tests/test_noise_gain.py::test_noise_gain_equals_monte_carlo_of_the_noise_response_on_a_linear_plant[ekf-discrete-update]",
        "tests/test_noise_gain.py::test_the_cart_of_issue_20_is_useless_and_the_cli_says_why",
        "tests/test_online.py::test_premises_on_the_estimate_need_no_states",
        "tests/test_parallel.py::test_reproduce_killed_midway_leaves_whole_files_and_resumes",
        "tests/test_reproduce_bench.py::test_reproduce_with_bench_adds_the_section_and_the_files",
        "tests/test_schema_cli.py::test_the_schema_case_runs_through_every_command",
        "tests/test_study_store.py::test_bench_resume_after_an_edit_refuses_and_names_the_key",
        "tests/test_symbolic_budget.py::test_check_pitch_loop_within_budget_prints_progress",
        "tests/test_symbolic_budget.py::test_pitch_loop_inverse_is_exact_without_cancel",
        "tests/test_uio.py::test_one_rule_equals_the_textbook_lti_uio[m1-p2]",
        "tests/test_uio.py::test_one_rule_equals_the_textbook_lti_uio[m2-p3]",
        "tests/test_units_invariance.py::test_same_verdict_and_estimate_in_other_units[ekf]",
        "tests/test_units_invariance.py::test_same_verdict_and_estimate_in_other_units[luenberger]",
        "tests/test_units_invariance.py::test_same_verdict_and_estimate_in_other_units[pi]",
        "tests/test_units_invariance.py::test_same_verdict_and_estimate_in_other_units[s2-ts]",
        "tests/test_units_invariance.py::test_same_verdict_and_estimate_in_other_units[s2]",
        "tests/test_units_invariance.py::test_same_verdict_and_estimate_in_other_units[smo-eoi]",
        "tests/test_units_invariance.py::test_same_verdict_and_estimate_in_other_units[uio]",
        "tests/test_schema.py::test_every_key_read_is_documented_and_every_documented_key_is_read",
        "tests/test_newcomer.py::test_from_an_empty_folder_new_check_run_plot_bench",
        "tests/test_outputs.py::test_a_200_run_montecarlo_prints_few_progress_lines_and_json",
        "tests/test_outputs.py::test_plot_draws_a_study_folder",
        "tests/test_outputs.py::test_sweep_draws_its_map_and_plot_redraws_it",
        "tests/test_run_api.py::test_the_tutorial_runs",
    }
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid in SLOW:
            item.add_marker(pytest.mark.slow)
