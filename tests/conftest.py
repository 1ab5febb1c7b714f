"""Suite-wide settings.

Hypothesis is derandomised: every run draws the same examples (seeded from each test's name),
so the suite's outcome does not depend on the run.  ``HYPOTHESIS_PROFILE=explore`` draws fresh
examples for local bug hunting.  The experiments' folder is on ``sys.path``, so that tests
import its driver and helpers (``run_all``, ``_local``) as the scripts do.

Markers: ``timing`` (signal timing, wall-clock limits) is left out of the default run (CI runs
``pytest -m timing``); ``slow`` marks the tests of :data:`SLOW`, those that take seconds each
(subprocesses, whole searches and sweeps, large optima, movies), and the ``timing`` ones, so
that ``python -m pytest -q -m "not slow"`` is the developer's quick suite; the default run
(the README's test command, what CI runs) includes them.
"""
import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

#: the slow tests, by module and function (every parametrisation; "*": every test of the
#: module): each took 2 s or more in a full run, most of the suite's time
SLOW = {
    "test_full_model_reference": "*",                # the independent reference: every test
    "test_explore_browser": "*",                     # the page in headless Chromium
    "test_full_model_periodic": (
        "test_agrees_with_the_independent_reference",
        "test_elements_are_cut_where_the_density_is_steep_and_the_estimate_holds",
        "test_tiny_turnover_tends_to_lambda_zero_with_its_derived_limit_and_slope",
        "test_no_element_is_cut_where_the_levels_converge_fast",
    ),
    "test_full_model_resolution": (
        "test_the_time_and_space_errors_add_up_to_the_error_against_the_reference",
        "test_a_tol_driven_state_is_checked_on_its_own_elements",
    ),
    "test_import": (
        "test_the_core_names_do_not_import_the_full_model",
        "test_submodules_are_attributes_of_their_packages_on_first_use",
    ),
    "test_ascent_kernels": (
        "test_default_search_unchanged",
        "test_unconverged_search_within_its_convergence",
    ),
    "test_asymptotics": (
        "test_layer_norms_by_finite_elements_converge",
        "test_leading_order_functionals_for_other_shapes",
    ),
    "test_blockdiag": (
        "test_block_route_converges_at_large_lambda",
        "test_block_route_falls_back_to_the_dense_route",
        "test_block_route_of_the_qcqp_agrees_with_the_dense_route",
        "test_optimize_and_search_through_blocks_equal_the_dense_forms",
    ),
    "test_cli": (
        "test_evaluate_named_protocol_through_python_dash_m",
        "test_python_dash_m_entry_point",
        "test_sweep_command_on_the_example_spec_through_python_dash_m",
        "test_unreadable_mode_table_exit_status",
    ),
    "test_continuum": (
        "test_cli_continuum_writes_a_segment_control_that_evaluate_reads",
        "test_continuum_optimum_against_fourier_limit",
        "test_error_estimate_is_conservative",
        "test_large_lambda_approaches_edge_layer_constant",
        "test_mechanical_and_chemical_parts_against_spectral",
        "test_polishing_recovers_what_the_eigen_solver_loses",
        "test_round_off_floor_against_long_double",
        "test_seam_jump_control_against_fourier_projection",
        "test_second_harmonic_space_contains_the_first",
        "test_segment_control_evaluate_matches_spectral",
        "test_small_lambda_slope_agrees_with_asymptotics",
    ),
    "test_docs": (
        "test_page_examples_run",
    ),
    "test_docs_pages": (
        "test_a_changed_table_makes_its_page_stale",
        "test_generated_pages_are_current",
        "test_generated_pages_are_in_the_navigation",
        "test_the_readme_set_up_times_are_read_from_the_set_up_table",
    ),
    "test_fast_routes": (
        "test_searches_agree",
    ),
    "test_fd": (
        "test_batch_matches_one_at_a_time",
        "test_discontinuous_controls_tol_1e9_raises",
        "test_off_grid_jumps_estimate_stays_honest",
    ),
    "test_files_and_errors": (
        "test_broken_pipe_is_quiet",
        "test_debug_shows_the_traceback",
        "test_out_naming_a_file_or_folder_is_a_message",
        "test_search_writes_distinct_gaits_true_counts_and_guards_its_folder",
    ),
    "test_full_model": (
        "test_density_collapse_and_blow_up_are_errors_not_nan",
    ),
    "test_full_model_continuum": (
        "test_mean_velocity_drives_the_segment_control_itself",
        "test_segment_fields_match_the_fourier_control_they_were_fitted_to",
    ),
    "test_gallery": (
        "test_example_runs_and_writes_its_image",
    ),
    "test_kernel_cache": (
        "test_damaged_cache_is_reported_once_cleared_and_recompiled",
        "test_unwritable_cache_locations_fall_back_with_one_warning",
        "test_a_second_checkout_loads_the_kernels_of_the_first",
        "test_damage_to_every_file_of_a_real_computation_repairs_bit_identically",
        "test_intact_files_that_numba_fails_to_load_are_kept",
    ),
    "test_memory_budget": (
        "test_fd_forms_in_blocks_of_basis_vectors_are_the_same",
        "test_peak_memory_stays_under_a_50MB_budget",
        "test_a_search_under_a_small_budget_gives_the_same_table",
    ),
    "test_movies": (
        "test_animate_command_reads_a_segment_control_and_its_lambda",
        "test_animate_command_writes_the_movie_and_a_summary",
        "test_animate_lambda_writes_one_frame_per_lambda",
        "test_animate_writes_a_gif_with_every_frame",
        "test_lambda_frames_resolve_the_edge_layer",
        "test_mp4_is_written_by_ffmpeg",
        "test_animate_command_without_a_periodic_state_is_one_line",
    ),
    "test_optimize": (
        "test_local_optimiser_reproducible_per_start",
    ),
    "test_outputs": (
        "test_main_job_in_a_fresh_clone_leaves_git_status_clean",
        "test_provenance_says_dirty_only_when_a_tracked_file_differs",
        "test_run_all_lists_the_scripts_as_a_script",
    ),
    "test_qcqp_small": (
        "test_same_optimum_and_certificate",
    ),
    "test_segment_basis": (
        "test_search_keeps_distinct_gaits_and_is_reproducible",
        "test_search_stays_below_the_optimum_and_its_gaits_are_feasible",
    ),
    "test_study": (
        "test_convergence_table_is_sane",
    ),
    "test_sweep": (
        "test_dask_is_imported_only_when_asked_for",
        "test_dask_local_cluster_gives_the_serial_table",
        "test_local_workers_run_single_threaded",
        "test_table_does_not_depend_on_worker_count_or_order",
    ),
    "test_sweep_faults": (
        "test_scheduler_that_does_not_answer_is_a_clear_error",
    ),
    "test_sweep_signals": (
        "test_resume_after_a_signal_from_inside_a_task",
    ),
    "test_symmetry": (
        "test_an_unconverged_ascent_returns_distinct_gaits_with_true_counts",
        "test_orbit_distance_is_the_minimum_over_the_phases",
    ),
    "test_workers": (
        "test_spawned_workers_still_work",
    ),
    "test_coupling": (
        "test_coupled_segment_space_is_the_restricted_independent_one",
        "test_coupled_never_beats_the_independent_optimum",
    ),
    "test_full_model_optimum": (
        "test_segment_optimum_small_eps_is_the_weak_optimum",
        "test_segment_optimum_at_finite_amplitude",
        "test_start_without_periodic_state_is_rescaled_from_a_fraction",
        "test_continuation_from_the_optimum_at_a_neighbouring_eps",
        "test_a_guess_slower_than_the_weak_start_is_not_used",
        "test_a_guess_starts_the_run_where_the_weak_optimum_has_no_state",
        "test_optimiser_rejects_points_that_leave_the_density_range",
    ),
    "test_interrupts": (
        "test_sigint_storm_on_compiled_calls_never_gives_a_system_error",
        "test_a_signal_during_the_interpreter_exit_is_ignored",
    ),
    "test_malloc": (
        "test_continuum_optima_reuse_their_temporaries",
    ),
    "test_polish_kernels": (
        "test_kernels_calling_lapack_by_name_load_from_the_cache",
    ),
    "test_nested_spaces": (
        "test_each_nested_level_is_the_space_of_its_degree",
        "test_leading_directions_are_splines_of_their_degree",
    ),
    "test_explore": (
        "test_without_plotly_the_command_says_how_to_install_it",
        "test_explore_adds_the_users_gaits",
    ),
    "test_signals_commands": (
        "test_a_signal_at_a_random_moment",
    ),
    "test_doubtful": (
        "test_a_control_evaluated_far_from_its_lambda_is_doubtful",
        "test_a_tolerance_not_met_is_doubtful",
    ),
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        module = Path(str(item.fspath)).stem
        names = SLOW.get(module, ())
        if names == "*" or item.originalname in names or item.get_closest_marker("timing"):
            item.add_marker(pytest.mark.slow)
