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
    ),
    "test_full_model_resolution": (
        "test_the_time_and_space_errors_add_up_to_the_error_against_the_reference",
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
    ),
    "test_memory_budget": (
        "test_fd_forms_in_blocks_of_basis_vectors_are_the_same",
        "test_peak_memory_stays_under_a_50MB_budget",
    ),
    "test_movies": (
        "test_animate_command_reads_a_segment_control_and_its_lambda",
        "test_animate_command_writes_the_movie_and_a_summary",
        "test_animate_lambda_writes_one_frame_per_lambda",
        "test_animate_writes_a_gif_with_every_frame",
        "test_lambda_frames_resolve_the_edge_layer",
        "test_mp4_is_written_by_ffmpeg_or_refused_before_any_work",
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
        "test_full_model_optimum_keeps_a_failed_case_with_its_reason",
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
    ),
    "test_interrupts": (
        "test_sigint_storm_on_compiled_calls_never_gives_a_system_error",
    ),
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        module = Path(str(item.fspath)).stem
        names = SLOW.get(module, ())
        if names == "*" or item.originalname in names or item.get_closest_marker("timing"):
            item.add_marker(pytest.mark.slow)
