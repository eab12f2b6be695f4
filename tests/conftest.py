import io
import json
import tomllib
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from vinedesign.cli import main

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "parts" / "two-tape-prototype.toml"

#: A roller motor three times as fast with a quarter of the reference encoder's counts (7 per motor
#: revolution, 0.056 mm a count): the simulated board runs in real time, so an end-to-end run grows
#: its metres in a third of the time while the encoder stays below the reference's edge rate.
QUICK_DRIVE = ["operation.growth_speed_mm_per_s=450", "roller_motor.no_load_speed_rpm=300",
               "roller_motor.encoder_counts_per_motor_rev=7"]


def cli_json(args: list[str]) -> dict:
    """Run one vinedesign command in-process; it must exit 0, and its stdout is one JSON object."""
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(args)
    assert code == 0, f"vinedesign {' '.join(args)} exited {code}"
    return json.loads(buf.getvalue())


def sets(items: list[str]) -> list[str]:
    """``--set`` arguments for ``section.key=value`` items."""
    return [a for item in items for a in ("--set", item)]


@pytest.fixture(scope="session")
def reference_path() -> Path:
    return REFERENCE


@pytest.fixture(scope="session")
def reference():
    from vinedesign.device import load_design

    return load_design(REFERENCE)


@pytest.fixture
def reference_raw() -> dict:
    """The reference design as a fresh, mutable TOML dict."""
    return tomllib.loads(REFERENCE.read_text())


#: Tests left out of the fast loop (``-m "not slow"``) because they are heavy, beside those marked
#: ``slow`` in their own files (real-time boards, the emulated Pico, the README sessions, PrusaSlicer,
#: the browser): the 30 slowest of the fast loop in a run of it on this 2-core machine, then those
#: over 4 s in a second run (the full suite, which CI runs, keeps them all). ``module::test`` covers
#: every parametrisation.
HEAVY = {
    "test_buildable.py::test_sampled_designs_that_the_rules_accept_build",
    "test_controller_cli.py::test_drive_wrinkles_every_tape_of_a_four_tape_board",
    "test_controller_cli.py::test_run_after_a_drive_wrinkle",
    "test_controller_firmware.py::test_full_program_run_matches_the_program",
    "test_controller_firmware.py::test_fuzz_thousands_of_random_lines_always_get_a_numbered_error_or_ok",
    "test_controller_firmware.py::test_live_commands_follow_the_program_rules",
    "test_controller_transactions.py::test_a_program_starts_from_the_tube_as_it_is",
    "test_design_presets.py::test_partial_files_work_in_commands",
    "test_end_device.py::test_reference_passes_the_check",
    "test_four_tape_device.py::test_bom_lists_six_servos_four_tape_guides_and_the_lower_pins",
    "test_four_tape_device.py::test_build_writes_single_watertight_shells_for_four_tapes",
    "test_four_tape_device.py::test_check_text_columns_align_over_both_cycles",
    "test_four_tape_device.py::test_the_two_tape_design_is_unchanged",
    "test_inverse_checked.py::test_a_reachable_turn_is_proposed_with_a_design_that_passes_the_check",
    "test_kit_project.py::test_the_manifest_lists_every_file_the_build_writes",
    "test_output_transaction.py::test_sigkill_at_random_moments",
    "test_plan3d.py::test_free_space_planner_matches_exhaustive_enumeration",
    "test_processes.py::test_serve_stopped_by_a_signal_leaves_no_worker",
    "test_property_designs.py::test_the_drawn_space_is_mostly_buildable",
    "test_sweep.py::test_csv_values_equal_the_model_for_valid_rows",
    "test_acceptance.py::test_an_accepted_design_builds_and_clears_and_a_refused_one_names_a_key",
    "test_architecture.py::test_an_installed_package_exports_a_configuration",
    "test_cli_fuzz.py::test_cli_fuzz",
    "test_controller_firmware.py::test_connection_cut_after_each_frame_leaves_the_old_pair_or_the_new_pair",
    "test_controller_firmware.py::test_live_wrinkles_name_a_tape_of_the_configuration",
    "test_four_tape_device.py::test_check_is_clean_over_both_cycles",
    "test_grow.py::test_grow_reaches_the_goal_through_clutter15_on_the_model_board",
    "test_grow.py::test_open_loop_has_no_plan_where_the_closed_loop_succeeds",
    "test_inverse_checked.py::test_a_turn_the_mechanism_collides_for_names_the_collision_and_the_furthest_value",
    "test_marker_mount.py::test_check_finds_no_collision_with_the_mount",
    "test_output_transaction.py::test_a_real_build_killed_at_random_moments",
    "test_plan_closed_loop.py::test_closed_loop_meaning_by_monte_carlo",
    "test_plan_freespace.py::test_weighted_cost_matches_brute_force",
    "test_plan_goal_region.py::test_closure_to_a_disc_matches_linprog_on_random_queries",
    "test_plan_robust.py::test_monte_carlo_rate_is_at_least_the_reported_probability",
    "test_plan_simulate.py::test_plot_paper_sequences",
    "test_property_designs.py::test_valid_meshes_or_a_clear_error",
    "test_studies.py::test_02_design_space",
    "test_studies.py::test_04_planning",
    "test_studies.py::test_05_variable_fold",
    "test_study_space.py::test_workspace_grows_with_wrinkles_and_four_tapes_reach_more",
    "test_sweep.py::test_cli_sweep_writes_results_and_reports",
    "test_sweep.py::test_one_key_line_plots_and_string_axis",
    "test_sweep.py::test_one_row_per_design_in_grid_order",
    "test_sweep_geometry.py::test_dask_scheduler_runs_the_builds",
    "test_sweep_geometry.py::test_geometry_sweep_builds_valid_rows_only",
    "test_sweep_validity.py::test_masks_agree_with_the_loader_on_a_dense_grid",
    "test_sweep_validity.py::test_rules_on_arrays_agree_with_the_loader",
    "test_web_api.py::test_check_is_the_check_commands",
    "test_web_api.py::test_four_tapes_offer_both_cycles_with_their_check",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if f"{item.path.name}::{item.originalname}" in HEAVY:
            item.add_marker(pytest.mark.slow)
